"""``data/screening.md`` (:mod:`pegexplore.report.screening_md`): the collapse table, the
screening's cells, the committed file regenerating from its table and `write_health_results`
writing it whole."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from test_results import OLD_README, readme  # noqa: F401 (readme: a fixture)

from pegexplore.paths import ROOT, for_profile
from pegexplore.report import screening_md
from pegexplore.workbook.session import Workbook
from test_selected_learner_figures import _screening_runs, _series


def _reprobed(runs: pd.DataFrame, episodes: list[int], drop: str = "") -> pd.DataFrame:
    """``runs`` with health series probed at ``episodes`` (0-based), without ``drop``."""
    def series(dead: float, rng: float) -> str:
        s = json.loads(_series(episodes, dead, rng))
        s.pop(drop, None)
        return json.dumps(s)

    return runs.assign(health_series=[series(d, r) for d, r in
                                      zip(runs.health_dead_heads, runs.health_ucb_range,
                                          strict=True)])


def _health_workbook(root: Path, profile: str) -> Workbook:
    """``profile``'s workbook in ``root`` with the hand-made screening table."""
    wb = Workbook.open(profile, root=root)
    wb.write_table("screening_runs", _screening_runs())
    return wb


def test_collapse_table_falls_back_to_every_probed_episode() -> None:
    """Runs that reach none of the default episodes: every probed episode is a row."""
    table = screening_md.collapse_table(_reprobed(_screening_runs(), [2, 6]))
    assert list(table["episode"]) == [3, 7]
    assert list(table["dead heads (median)"]) == [3.0, 3.0]


def test_collapse_table_skips_unprobed_episodes_and_measures() -> None:
    """Asked-for episodes that were not probed are skipped (the later ones kept); a measure
    the series lack is NaN."""
    runs = _reprobed(_screening_runs(), [4, 9, 14, 19, 24, 29, 34, 39], drop="mean_range")
    table = screening_md.collapse_table(runs, episodes=(20, 22, 40))
    assert list(table["episode"]) == [20, 40]
    assert table["max_a mean range (median)"].isna().all()
    assert list(table["UCB range (median)"]) == [0.001, 0.001]


def test_screening_markdown_cells() -> None:
    """The screening's markdown: an empty or ``{}`` point is "-", one seed gives no s.e."""
    runs = pd.DataFrame([
        {"task": "A", "method": "ours", "seed": 0, "point": p, "successes": s,
         "health_dead_heads": 0.0, "health_ucb_range": 2.0, "health_novelty_ratio": 1.5}
        for p, s in (("", 5), ("{}", 7), ('{"learner.tau": 0.01}', 6))])
    lines = screening_md.screening_markdown(runs).splitlines()
    assert lines[4:7] == [
        "| ours | - | 1 | 5.0 | 0 | 2 | 1.5 | yes |",
        "| ours | - | 1 | 7.0 | 0 | 2 | 1.5 | yes |",
        "| ours | tau=0.01 | 1 | 6.0 | 0 | 2 | 1.5 | yes |"]
    assert lines[-1] == "| ours | - | healthy | 7 |"


def test_collapse_table_reproduces_the_literal_runs_probes() -> None:
    table = screening_md.collapse_table(_screening_runs())
    assert list(table["episode"]) == [20, 40]
    row = table.iloc[1]
    assert row["seeds"] == 3 and row["successes so far (mean)"] == 20
    assert row["dead heads (median)"] == 3 and row["max_a mean range (median)"] == 0.001
    block = screening_md.health_block(_screening_runs())
    assert "no healthy" not in block and "advantage_output=neg_softplus" in block


@pytest.mark.parametrize("profile", ["default", "quick"])
def test_the_health_results_regenerate_from_data(profile: str) -> None:
    """The committed ``data/screening.md`` (``data/<profile>/screening.md``) is what
    ``write_health_results`` makes of the committed screening table."""
    paths = for_profile(profile, ROOT)
    if not (paths.data / "screening_runs.csv").is_file():
        pytest.skip(f"{profile} has no screening table yet (pegexplore screen)")
    wb = Workbook.open(profile)
    runs = wb.read_table("screening_runs")
    path = paths.data / screening_md.HEALTH_NAME
    assert path.read_text() == screening_md.health_markdown(wb, runs), \
        f"{path} is stale: rerun 06_learner_health (make figures)"


@pytest.mark.parametrize(("profile", "folder", "link"), [
    ("default", "data", "../docs/learner-health.md"),
    ("quick", "data/quick", "../../docs/learner-health.md"),
    ("smoke", "build/smoke/data", "../../../docs/learner-health.md")])
def test_write_health_results_writes_the_profiles_screening_md(
        tmp_path: Path, readme: Path,  # noqa: F811 (the fixture)
        profile: str, folder: str, link: str) -> None:
    """Every profile's screening table gives its ``screening.md`` beside it, whole: a title,
    the protocol's link (relative to the file) and the health block naming the table; the
    block is returned and the README is left alone."""
    wb = _health_workbook(tmp_path, profile)
    (wb.paths.data / screening_md.HEALTH_NAME).write_text("stale\n")
    block = screening_md.write_health_results(wb)
    runs = wb.read_table("screening_runs")
    assert block == screening_md.health_block(runs, f"{folder}/screening_runs.csv")
    assert "advantage_output=neg_softplus" in block
    assert (tmp_path / folder / "screening.md").read_text() == (
        f"# Learner health: the screening's tables ({profile} profile)\n\n"
        f"The protocol, the measures and the selection rule: [`docs/learner-health.md`]"
        f"({link}).\n\n" + block)
    assert readme.read_text() == OLD_README


def test_write_health_results_without_the_table_returns_none(tmp_path: Path,
                                                             readme: Path  # noqa: F811
                                                             ) -> None:
    """No screening table: None, and nothing is written."""
    wb = Workbook.open("default", root=tmp_path)
    assert screening_md.write_health_results(wb) is None
    assert not (wb.paths.data / screening_md.HEALTH_NAME).exists()
    assert readme.read_text() == OLD_README
