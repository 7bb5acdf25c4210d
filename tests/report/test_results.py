"""The written report (:mod:`pegexplore.report.results`): the status paragraph, the results
section keeping the claims it is given, `write_report`'s markdown, provenance and RESULTS.md,
all in a scratch root; none of them touches a README."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from test_claims import ABORT_LINE, DESIGN_LINE, _abort_rows, _workbook
from test_context import _v

from pegexplore import paths
from pegexplore.report.claims import evaluate_claims, pending_claims
from pegexplore.report.context import ResultsContext
from pegexplore.report.results import (
    results_markdown,
    results_path,
    results_section,
    results_status,
    write_report,
)
from pegexplore.report.rule import VERDICT_RULE
from pegexplore.stats.verdicts import verdict_table
from pegexplore.workbook.session import Workbook
from test_selected_learner_figures import _fig3_runs


def _walled(df: pd.DataFrame, total: float) -> pd.DataFrame:
    """``df`` with ``wall_s`` spread evenly to sum to ``total``."""
    return df.assign(wall_s=total / len(df))


COMMITTED_FIG3 = paths.ROOT / "data" / "fig3_runs.csv"
"""The committed Fig. 3 table (the results section needs its real columns), read before any
test moves ``ROOT``."""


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


def _report_head(wb: Workbook, counts: str) -> str:
    """The report's first lines, ``counts`` its verdict counts."""
    return (f"# Replication report ({wb.profile.name} profile)\n\n{counts}\n\n"
            f"{VERDICT_RULE}\n")


def _manifest_entry(wb: Workbook) -> dict[str, object]:
    """The manifest's entry for the report."""
    return json.loads((wb.paths.figures / "manifest.json").read_text())["replication_report"]


def _default_workbook(root: Path) -> tuple[Workbook, pd.DataFrame]:
    """The default profile in ``root`` with the committed Fig. 3 table only, and its claims
    without the first C1 verdict (so that claims recomputed from the tables would differ)."""
    wb = Workbook.open("default", root=root)
    shutil.copy2(COMMITTED_FIG3, wb.paths.data / "fig3_runs.csv")
    claims = evaluate_claims(wb)
    return wb, claims.drop(index=claims.index[claims["claim"].str.startswith("C1 ")][0])


def test_status_counts_hours_and_lists_what_is_run(tmp_path: Path) -> None:
    """The status paragraph of a non-default profile: hours at the rounding boundary
    (7,560 s on 2 cores = 1.05 h), "X and Y" for two parts, no protocol-shape remark."""
    wb = Workbook.open("smoke", root=tmp_path)
    fig3 = _walled(_fig3_runs(selected=False), 7560.0)
    fig5 = pd.DataFrame({"wall_s": [360.0], "seed": [0]})
    design = pd.DataFrame({"wall_s": [10.0]})
    ctx = ResultsContext(wb=wb, fig3=fig3, verdicts={}, design=design)
    assert results_status(ctx) == (
        "**Status.** The **smoke profile** (3 seeds per configuration, every method and "
        "condition) is run for **Figs. 3 and C9/C10**; their figures, tables (`data/`) and "
        "provenance (`figures/manifest.json`: commit, config hashes, seeds, wall time) are "
        "committed, and the claims table below is judged on them. Compute: Fig. 3 took 7,560 "
        "core-seconds of runs (1.1 h on the 2 cores), C9/C10 10.\n")
    ctx = ResultsContext(wb=wb, fig3=fig3, verdicts={}, fig5=fig5)
    assert "**Figs. 3, 5**;" in results_status(ctx)
    assert "Fig. 5 360 (0.1 h)." in results_status(ctx)


def test_results_section_keeps_the_given_claims(tmp_path: Path) -> None:
    """``results_section`` writes the claims it is given (a made-up C1 effect of +42 against
    UCB-greedy, a method the table does not have), not ones judged from the tables again."""
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", _fig3_runs(selected=False).assign(
        episodes=10, first_success_episode=0))
    given = pd.DataFrame({"_verdict": [_v("C1 task A: ours > ucb-greedy (successful episodes)",
                                          "supported", 42.0)]})
    text = results_section(wb, given)
    assert "ours - UCB-greedy = +42.0 on A (95% BCa CI [42.0, 42.0]) successful" in text
    assert text.endswith("\nThe claims table below is written by `05_replication_report` from "
                         "the smoke profile's tables.\n")


def test_write_report_lists_counts_and_pending_groups(tmp_path: Path, readme: Path) -> None:
    """A partly run smoke profile: counts line, the verdict table, the "Not yet judged" list;
    the same markdown in figures/, its provenance recorded, the README left alone."""
    wb = _workbook(tmp_path)
    claims = evaluate_claims(wb)
    md = write_report(wb, claims, notebook="05_replication_report")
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
    claims = evaluate_claims(wb)
    md = write_report(wb, claims, notebook="nb")
    counts = "18 verdicts: supported 12, inconclusive 5, not supported 1"
    assert md == _report_head(wb, counts) + verdict_table(list(claims["_verdict"]))
    assert _manifest_entry(wb)["notebook"] == "notebooks/nb.ipynb"
    assert readme.read_text() == OLD_README


def test_write_report_for_the_default_profile_writes_results_md(tmp_path: Path,
                                                                readme: Path) -> None:
    """The default profile's report also writes RESULTS.md in its top folder, whole: a title,
    the results section and the claims table (with the pending list) from the claims given;
    the README is left alone."""
    wb, claims = _default_workbook(tmp_path)
    results = results_section(wb, claims)  # differs from the tables' (C1 left out)
    (tmp_path / "RESULTS.md").write_text("stale\n")
    md = write_report(wb, claims, notebook="05_replication_report")
    pending = "".join(f"- {line}\n" for line in pending_claims(wb))
    table = verdict_table(list(claims["_verdict"])) + NOT_YET + pending
    assert md.endswith(table)
    assert results_path(wb) == tmp_path / "RESULTS.md"
    text = (tmp_path / "RESULTS.md").read_text()
    assert text == results_markdown(wb, table, claims)
    assert text.startswith("# Results (default profile)\n\n*Generated by ")
    assert text.endswith("\n" + results + "\n## Claims\n\n" + VERDICT_RULE + "\n"
                         + table)
    assert readme.read_text() == OLD_README
    assert _manifest_entry(wb)["profile"] == "default"


def test_write_report_of_another_profile_writes_no_results_md(tmp_path: Path,
                                                              readme: Path) -> None:
    """Only the default profile has a RESULTS.md: the smoke report writes none."""
    wb = _workbook(tmp_path)
    assert results_path(wb) is None
    write_report(wb, evaluate_claims(wb), notebook="nb")
    assert not (tmp_path / "RESULTS.md").exists()
    assert not list(tmp_path.rglob("RESULTS.md"))
