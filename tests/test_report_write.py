"""What the notebooks end with: `report.verdicts_for`'s table, `pending_claims` per profile,
`write_report`'s markdown, provenance and RESULTS.md, and `write_health_results`'
``data/screening.md``, all in a scratch root; none of them touches a README."""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import pytest

from pegexplore import paths, report
from pegexplore.stats import verdict_table
from pegexplore.workbook.session import Workbook
from test_learner_health_report import _screening_runs
from test_report import _abort_rows, _write

COMMITTED_FIG3 = paths.ROOT / "data" / "fig3_runs.csv"
"""The committed Fig. 3 table (the results section needs its real columns), read before any
test moves ``ROOT``."""
COLUMNS = ["claim", "verdict", "effect", "95% CI", "n", "detail"]
PENDING_DETAIL = "the table it is judged on is not written yet"
DESIGN_LINE = ("C9, C10 (design ablations): `fig3_design.csv` not written yet "
               "(notebook `01_ablation`)")
ABORT_LINE = ("C11 over seeds per abort threshold: `robot_abort_runs.csv` not written yet "
              "(notebook `04_robot_log`)")
NOT_YET = "\n**Not yet judged** (the profile's runs for them are not made yet):\n\n"


OLD_README = "# Title\n\nwritten by hand | kept\n\ntrailing text, no newline"


@pytest.fixture
def readme(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``tmp_path/README.md``, a hand-written README in the scratch root (also made
    ``pegexplore.paths.ROOT``): the writers must leave it as it is."""
    monkeypatch.setattr(paths, "ROOT", tmp_path)
    path = tmp_path / "README.md"
    path.write_text(OLD_README)
    return path


def _workbook(root: Path, profile: str = "smoke", **changes: object) -> Workbook:
    """A workbook of ``profile`` in ``root`` with test_report's hand-made tables (no design
    ablations, no abort runs); ``changes`` replace fields of the profile."""
    wb = Workbook.open(profile, root=root)
    _write(wb)
    return dataclasses.replace(wb, profile=dataclasses.replace(wb.profile, **changes)) \
        if changes else wb


@pytest.fixture(scope="module")
def judged(tmp_path_factory: pytest.TempPathFactory) -> tuple[Workbook, pd.DataFrame]:
    """The smoke workbook of :func:`_workbook` and its claims (read only)."""
    wb = _workbook(tmp_path_factory.mktemp("judged"))
    return wb, report.evaluate_claims(wb)


def _rows_of(claims: pd.DataFrame, ids: Sequence[str]) -> pd.DataFrame:
    """The rows of ``claims`` whose first word is one of ``ids``, in the order of ``ids``."""
    first = [c.split()[0] for c in claims["claim"]]
    order = [i for c in ids for i, f in enumerate(first) if f == c]
    return claims.iloc[order].drop(columns="_verdict").reset_index(drop=True)


def test_verdicts_for_gives_the_requested_claims_in_order_once(judged) -> None:
    """Rows of the requested ids in the requested order (repeats dropped; C1 is not C12),
    then one "not yet judged" row per id without a verdict; a fresh index, the report's
    columns without `_verdict`, no NaN."""
    wb, claims = judged
    out = report.verdicts_for(wb, ["C3", "C1", "C9", "C3", "C11", "C10"])
    want = _rows_of(claims, ["C3", "C1", "C11"])
    assert [c.split()[0] for c in want["claim"]] == ["C3"] + ["C1"] * 4 + ["C11"]
    assert list(out.columns) == COLUMNS
    assert list(out.index) == list(range(len(want) + 2))
    pd.testing.assert_frame_equal(out.iloc[:len(want)], want)
    pending = out.iloc[len(want):]
    assert list(pending["claim"]) == ["C9", "C10"]
    assert set(pending["verdict"]) == {"not yet judged"}
    assert set(pending["detail"]) == {PENDING_DETAIL}
    assert (pending[["effect", "95% CI", "n"]] == "").all().all()
    assert not out.isna().any().any()


def test_verdicts_for_without_missing_ids_has_only_judged_rows(judged) -> None:
    """Every requested id judged: exactly their rows, no "not yet judged" row."""
    wb, claims = judged
    out = report.verdicts_for(wb, ("C8", "C2"))
    pd.testing.assert_frame_equal(out, _rows_of(claims, ["C8", "C2"]))


def test_verdicts_for_only_missing_ids_lists_them_in_order(judged) -> None:
    """Ids none of which is judged yet: one row each, in the requested order."""
    wb, _ = judged
    out = report.verdicts_for(wb, ["C10", "C9", "C10"])
    assert out[["claim", "verdict", "detail"]].to_dict("records") == [
        {"claim": c, "verdict": "not yet judged", "detail": PENDING_DETAIL}
        for c in ("C10", "C9")]
    # the columns of a judged table, empty where nothing is judged (a notebook's table keeps
    # its shape before and after the runs)
    assert list(out.columns) == list(report.verdicts_for(wb, ["C1"]).columns)
    assert (out.drop(columns=["claim", "verdict", "detail"]) == "").all().all()
    assert list(report.verdicts_for(wb, []).columns) == list(out.columns)


def test_pending_claims_lists_only_the_missing_tables(judged) -> None:
    """The smoke workbook lacks the design and abort tables: their two lines, in order."""
    wb, _ = judged
    assert report.pending_claims(wb) == [DESIGN_LINE, ABORT_LINE]


@pytest.mark.parametrize(("design_ablations", "tasks", "listed"), [
    (True, ("A", "B"), True), (False, ("A", "B"), False), (True, ("B",), False),
    (False, ("B",), False)])
def test_pending_claims_asks_for_design_ablations_only_when_the_profile_runs_them(
        tmp_path: Path, design_ablations: bool, tasks: tuple[str, ...], listed: bool) -> None:
    """The design table is pending only for a profile with design ablations and task A."""
    wb = _workbook(tmp_path, design_ablations=design_ablations, tasks=tasks)
    assert report.pending_claims(wb) == [DESIGN_LINE] * listed + [ABORT_LINE]


def _report_head(wb: Workbook, counts: str) -> str:
    """The report's first lines, ``counts`` its verdict counts."""
    return (f"# Replication report ({wb.profile.name} profile)\n\n{counts}\n\n"
            f"{report.VERDICT_RULE}\n")


def _manifest_entry(wb: Workbook) -> dict[str, object]:
    """The manifest's entry for the report."""
    return json.loads((wb.paths.figures / "manifest.json").read_text())["replication_report"]


def test_write_report_lists_counts_and_pending_groups(tmp_path: Path, readme: Path) -> None:
    """A partly run smoke profile: counts line, the verdict table, the "Not yet judged" list;
    the same markdown in figures/, its provenance recorded, the README left alone."""
    wb = _workbook(tmp_path)
    claims = report.evaluate_claims(wb)
    md = report.write_report(wb, claims, notebook="05_replication_report")
    want = (_report_head(wb, "17 verdicts: supported 12, inconclusive 5; 2 groups of claims "
                             "not yet judged")
            + verdict_table(list(claims["_verdict"])) + NOT_YET
            + f"- {DESIGN_LINE}\n- {ABORT_LINE}\n")
    assert md == want
    assert (wb.paths.figures / "replication_report.md").read_text() == want
    entry = _manifest_entry(wb)
    assert entry["notebook"] == "notebooks/05_replication_report.ipynb"
    assert entry["profile"] == "smoke"
    assert readme.read_text() == OLD_README


def test_write_report_with_every_table_has_no_pending_part(tmp_path: Path,
                                                           readme: Path) -> None:
    """Nothing pending (no design ablations in the profile, the abort runs written): the
    counts line ends after the counts and no "Not yet judged" list follows the table."""
    wb = _workbook(tmp_path, design_ablations=False)
    wb.write_table("robot_abort_runs", pd.DataFrame(_abort_rows(1.0, [-1, -1, 5000, -1])))
    claims = report.evaluate_claims(wb)
    md = report.write_report(wb, claims, notebook="nb")
    counts = "18 verdicts: supported 12, inconclusive 5, not supported 1"
    assert md == _report_head(wb, counts) + verdict_table(list(claims["_verdict"]))
    assert _manifest_entry(wb)["notebook"] == "notebooks/nb.ipynb"
    assert readme.read_text() == OLD_README


def _default_workbook(root: Path) -> tuple[Workbook, pd.DataFrame]:
    """The default profile in ``root`` with the committed Fig. 3 table only, and its claims
    without the first C1 verdict (so that claims recomputed from the tables would differ)."""
    wb = Workbook.open("default", root=root)
    shutil.copy2(COMMITTED_FIG3, wb.paths.data / "fig3_runs.csv")
    claims = report.evaluate_claims(wb)
    return wb, claims.drop(index=claims.index[claims["claim"].str.startswith("C1 ")][0])


def test_write_report_for_the_default_profile_writes_results_md(tmp_path: Path,
                                                                readme: Path) -> None:
    """The default profile's report also writes RESULTS.md in its top folder, whole: a title,
    the results section and the claims table (with the pending list) from the claims given;
    the README is left alone."""
    wb, claims = _default_workbook(tmp_path)
    results = report.results_section(wb, claims)  # differs from the tables' (C1 left out)
    (tmp_path / "RESULTS.md").write_text("stale\n")
    md = report.write_report(wb, claims, notebook="05_replication_report")
    pending = "".join(f"- {line}\n" for line in report.pending_claims(wb))
    table = verdict_table(list(claims["_verdict"])) + NOT_YET + pending
    assert md.endswith(table)
    assert report.results_path(wb) == tmp_path / "RESULTS.md"
    text = (tmp_path / "RESULTS.md").read_text()
    assert text == report.results_markdown(wb, table, claims)
    assert text.startswith("# Results (default profile)\n\n*Generated by ")
    assert text.endswith("\n" + results + "\n## Claims\n\n" + report.VERDICT_RULE + "\n"
                         + table)
    assert readme.read_text() == OLD_README
    assert _manifest_entry(wb)["profile"] == "default"


def test_write_report_of_another_profile_writes_no_results_md(tmp_path: Path,
                                                              readme: Path) -> None:
    """Only the default profile has a RESULTS.md: the smoke report writes none."""
    wb = _workbook(tmp_path)
    assert report.results_path(wb) is None
    report.write_report(wb, report.evaluate_claims(wb), notebook="nb")
    assert not (tmp_path / "RESULTS.md").exists()
    assert not list(tmp_path.rglob("RESULTS.md"))


def _health_workbook(root: Path, profile: str) -> Workbook:
    """``profile``'s workbook in ``root`` with the hand-made screening table."""
    wb = Workbook.open(profile, root=root)
    wb.write_table("screening_runs", _screening_runs())
    return wb


@pytest.mark.parametrize(("profile", "folder", "link"), [
    ("default", "data", "../docs/learner-health.md"),
    ("quick", "data/quick", "../../docs/learner-health.md"),
    ("smoke", "build/smoke/data", "../../../docs/learner-health.md")])
def test_write_health_results_writes_the_profiles_screening_md(
        tmp_path: Path, readme: Path, profile: str, folder: str, link: str) -> None:
    """Every profile's screening table gives its ``screening.md`` beside it, whole: a title,
    the protocol's link (relative to the file) and the health block naming the table; the
    block is returned and the README is left alone."""
    wb = _health_workbook(tmp_path, profile)
    (wb.paths.data / report.HEALTH_NAME).write_text("stale\n")
    block = report.write_health_results(wb)
    runs = wb.read_table("screening_runs")
    assert block == report.health_block(runs, f"{folder}/screening_runs.csv")
    assert "advantage_output=neg_softplus" in block
    assert (tmp_path / folder / "screening.md").read_text() == (
        f"# Learner health: the screening's tables ({profile} profile)\n\n"
        f"The protocol, the measures and the selection rule: [`docs/learner-health.md`]"
        f"({link}).\n\n" + block)
    assert readme.read_text() == OLD_README


def test_write_health_results_without_the_table_returns_none(tmp_path: Path,
                                                             readme: Path) -> None:
    """No screening table: None, and nothing is written."""
    wb = Workbook.open("default", root=tmp_path)
    assert report.write_health_results(wb) is None
    assert not (wb.paths.data / report.HEALTH_NAME).exists()
    assert readme.read_text() == OLD_README
