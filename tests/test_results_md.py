"""RESULTS.md (the results section and the claims table) is generated from the committed
tables (`report.results_markdown`, written whole by 05_replication_report for the default
profile)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from pegexplore import report
from pegexplore.learner import presets
from pegexplore.paths import ROOT
from pegexplore.stats.verdicts import verdict_table
from pegexplore.workbook.session import Workbook

TABLES = ("fig3_runs.csv", "fig3_design.csv", "fig4_runs.csv", "fig5_runs.csv",
          "fig5_demos.csv", "robot_abort_runs.csv", "robot_log_summary.json")


@pytest.fixture(autouse=True)
def _committed_selection(monkeypatch: pytest.MonkeyPatch) -> None:
    """RESULTS.md is generated with the committed selection (its labels, e.g. "no healthy
    configuration", are in the claims' details), not the tests' empty one."""
    committed = Path(presets.__file__).parents[1] / "selected.toml"
    monkeypatch.setattr(presets, "SELECTION_FILE", committed)
    monkeypatch.setenv(presets.SELECTION_ENV, str(committed))


def test_results_md_regenerates_from_the_committed_tables() -> None:
    """Every claim of the default profile is judged (nothing pending), and the results section
    and claims table computed from data/ are the committed RESULTS.md byte for byte."""
    wb = Workbook.open("default")
    assert report.results_path(wb) == ROOT / "RESULTS.md"
    assert report.pending_claims(wb) == []
    claims = report.evaluate_claims(wb)
    want = report.results_markdown(wb, verdict_table(list(claims["_verdict"])), claims)
    committed = (ROOT / "RESULTS.md").read_text()
    section = report.results_section(wb, claims)
    assert section in committed, "RESULTS.md is stale: rerun 05_replication_report " \
        "(make figures)"
    assert committed == want


@pytest.fixture
def copied(tmp_path) -> Workbook:
    """The default profile's committed tables in a scratch root."""
    wb = Workbook.open("default", root=tmp_path)
    for name in TABLES:
        shutil.copy2(ROOT / "data" / name, wb.paths.data / name)
    return wb


def test_extra_columns_and_rows_extend_the_section_without_changing_it(copied) -> None:
    """Later tables may carry more columns (a learner-health summary) and more rows (other
    learner configurations, variants): the known rows stay, the new ones are added."""
    wb = copied
    before = report.results_section(wb)
    fig3 = wb.read_table("fig3_runs")
    extra = fig3[fig3.method == "ours"].assign(method="ours-literal", sweep=lambda d: d.sweep
                                               + "-literal", hash=lambda d: d.hash + "x")
    wb.write_table("fig3_runs", pd.concat([fig3, extra]).assign(dead_heads=0))
    fig5 = wb.read_table("fig5_runs")
    new = fig5[fig5.variant == "ddpgfd"].assign(variant="ddpgfd literal",
                                               hash=lambda d: d.hash + "x")
    wb.write_table("fig5_runs", pd.concat([fig5, new]).assign(learner="selected"))
    for name in ("fig4_runs", "fig3_design", "robot_abort_runs"):
        wb.write_table(name, wb.read_table(name).assign(dead_heads=0))
    after = report.results_section(wb)
    assert "| ours-literal, literal equations | 18.1 +- 1.8 (lr 1e-3) | 17.9 +- 3.2 (lr 3e-4) |" \
        in after
    # the extra variant's rows are copies of DDPGfD's (both learners' data): its cells are
    # DDPGfD's on the leading learner's data, not bold
    lead = next(line for line in before.splitlines()
                if line.startswith("| DDPGfD on our exploration data"))
    cell = lead.split(" | ")[1].strip("*")
    tag = lead.split(" | ")[0].removeprefix("| DDPGfD on our exploration data")
    assert f"| ddpgfd literal{tag} | {cell} |" in after
    new_lines = set(after.splitlines()) - set(before.splitlines())
    # only the new rows, and the compute total (more runs) differ
    assert all("literal" in line or line.startswith("**Status.**") for line in new_lines), \
        new_lines


def test_missing_tables_leave_their_blocks_out(copied) -> None:
    wb = copied
    for name in ("fig4_runs.csv", "fig5_runs.csv", "fig3_design.csv", "robot_abort_runs.csv"):
        (wb.paths.data / name).unlink()
    text = report.results_section(wb)
    assert "Fig. 3 took" in text and "| ours, selected learner |" in text
    assert "Fig. 4" not in text and "Fig. 5" not in text and "C9" not in text
    assert "**Figs. 3**" in text
