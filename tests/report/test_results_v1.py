"""``RESULTS.md``'s blocks with Fig. 3's v1 table beside the v0 one
(:func:`pegexplore.report.results_fig3.results_fig3`,
:func:`pegexplore.report.results_health.results_health`): the v1 tasks' block first, its
bullets reading the claims tagged "(v1 tasks)", the v0 block titled with what steering to
the goal solves there, on the quick profile's committed tables (both versions written)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from pegexplore import experiments as ex
from pegexplore.report.claims import evaluate_claims
from pegexplore.report.claims_fig3 import control_rate
from pegexplore.report.context import ResultsContext
from pegexplore.report.formatting import mean_se
from pegexplore.report.results_fig3 import results_fig3
from pegexplore.report.results_health import results_health
from pegexplore.workbook.session import Workbook


@pytest.fixture(scope="module")
def quick_ctx() -> ResultsContext:
    wb = Workbook.open("quick")
    if not (wb.paths.data / "fig3_v1_runs.csv").is_file():
        pytest.skip("the quick profile's v1 Fig. 3 table is not committed")
    return ResultsContext.load(wb, evaluate_claims(wb))


def _verdict(ctx: ResultsContext, claim: str) -> str:
    return ctx.verdicts[claim].verdict


def test_the_v1_block_leads_and_reads_the_v1_claims(quick_ctx: ResultsContext) -> None:
    md = results_fig3(quick_ctx)
    v1, v0 = md.index("Fig. 3 on the calibrated v1 tasks"), md.index("Fig. 3 on the v0 tasks")
    assert v1 < v0
    assert md.index("figures/fig3_ablation_v1.png") < v0 < md.index("figures/fig3_ablation.png")
    # the C1 vs UCB-greedy bullet of each block quotes that block's own verdicts
    c1 = "C1 task {}{}: ours > ucb-greedy (successful episodes)"
    v1_a = _verdict(quick_ctx, c1.format("A", " (v1 tasks)"))
    v0_tag = quick_ctx.fig3_tag("A")
    assert v0_tag.startswith(" (v0 tasks")
    v0_a = _verdict(quick_ctx, c1.format("A", v0_tag))
    v1_block, v0_block = md[:v0], md[v0:]
    assert f"C1 vs UCB-greedy *{v1_a}*" in v1_block
    assert f"C1 vs UCB-greedy *{v0_a}*" in v0_block or f"*{v0_a}* on both tasks" in v0_block
    rate = control_rate(quick_ctx.fig3, "A")
    assert rate is not None and f"steering to the goal solves {rate:.0%} of A" in v0_block
    # the UCB landscape is a v0 figure: named in the v0 block only
    assert "ucb_landscape" not in v1_block and "ucb_landscape" in v0_block


def test_the_v1_health_block_leads(quick_ctx: ResultsContext) -> None:
    md = results_health(quick_ctx)
    assert md.startswith("Learner health of Fig. 3's runs on the v1 tasks")
    assert "Health check of ours' selected learner on task A of the calibrated v1 tasks" in md
    # the v1 rows all carry the probes: no "run before the probes existed" line for them
    assert "before the probes existed" not in md.split("Health check")[0]


def test_without_a_v1_table_the_blocks_are_the_v0_ones(quick_ctx: ResultsContext) -> None:
    import dataclasses

    ctx = dataclasses.replace(quick_ctx, fig3_v1=None, design_v1=None,
                              fig3_tag=lambda _t: "", design_tag="")
    md = results_fig3(ctx)
    assert md.startswith("| Fig. 3 (quick, 3 seeds)") and "v1" not in md


def test_v1_claims_carry_the_v1_selection_labels(monkeypatch: pytest.MonkeyPatch) -> None:
    """The v1 Fig. 3 claims are labelled from the selection in effect on v1 (v0's until the
    v1 screening writes its own), the v0 claims from v0's."""
    from pegexplore.report import claims as claims_module

    wb = Workbook.open("quick")
    if not (wb.paths.data / "fig3_v1_runs.csv").is_file():
        pytest.skip("the quick profile's v1 Fig. 3 table is not committed")
    seen: list[tuple[str, dict[str, str]]] = []
    monkeypatch.setattr(claims_module, "selection_label",
                        lambda m, version="v0": f"{m}@{version}")

    def spy(fig3, labels=None, version=""):  # type: ignore[no-untyped-def]
        seen.append((version if isinstance(version, str) else "v0-tagged", dict(labels or {})))
        return []

    monkeypatch.setattr(claims_module, "fig3_claims", spy)
    claims_module.evaluate_claims(wb)
    by_tag = dict(seen)
    assert set(by_tag[" (v1 tasks)"].values()) == {f"{m}@v1" for m in ("ours", "qnet",
                                                                          "ucb-greedy")}
    assert set(by_tag["v0-tagged"].values()) == {f"{m}@v0" for m in ("ours", "qnet",
                                                                      "ucb-greedy")}


def test_the_v0_selections_rows_close_the_v1_table_only(quick_ctx: ResultsContext,
                                                        tmp_path: Path) -> None:
    v1 = quick_ctx.v1_context()
    assert v1 is not None
    ours = v1.fig3[(v1.fig3.method == "ours") & (v1.fig3.task == "A")]
    old = ours.assign(learner_preset="selected", selection="v0", successes=ours.successes + 100,
                      sweep="fig3v1-A-ours-v0selection")
    wb = dataclasses.replace(quick_ctx.wb,
                             paths=dataclasses.replace(quick_ctx.wb.paths, data=tmp_path))
    assert "v0 screening's selection" not in results_fig3(dataclasses.replace(quick_ctx, wb=wb))
    wb.write_table(ex.V0_SELECTION_TABLE, old)
    v1_block, v0_block = results_fig3(dataclasses.replace(quick_ctx, wb=wb)).split(
        "Fig. 3 on the v0 tasks")
    rows = [line for line in v1_block.splitlines() if "v0 screening's selection" in line]
    best = ex.BestRuns(old)("A", "ours", "selected")
    assert len(rows) == 1 and mean_se(best.successes) in rows[0]
    assert rows[0].split(" | ")[2].startswith("-")  # no task-B rows: a dash
    assert "v0 screening's selection" not in v0_block
