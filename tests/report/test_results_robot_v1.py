"""C11 on the v1 tasks in the report: the verdicts of the v1 robot tables come first and are
labelled "v1 tasks", v0's follow labelled "v0 tasks" (untagged, as committed, without v1's
tables); RESULTS.md's robot block shows v1's figures and verdicts first, v0's beside them,
and the latest first gradient step where the table records it."""

from __future__ import annotations

import json

import pandas as pd
from test_context import _v
from test_results_later import C11, ROBOT_HEAD, _later_ctx, _robot_one_learner

from pegexplore.report.claims import robot_verdicts
from pegexplore.report.claims_later import robot_abort_claims, robot_abort_prefix, robot_claims
from pegexplore.report.results_later import results_robot
from pegexplore.workbook.session import Workbook
from test_selected_learner_figures import _fig3_runs

C11_V1 = C11.replace("(emulated, ", "(emulated, v1 tasks, ")
C11_V0 = C11.replace("(emulated, ", "(emulated, v0 tasks, ")


def _v1_runs() -> pd.DataFrame:
    """The one-learner robot table on v1, with every seed's first gradient step (2, 3)."""
    runs = _robot_one_learner()
    return runs.assign(sweep=runs.sweep.str.replace("robot-", "robotv1-"),
                       first_update_step=[2, 3, 2, 2] * 3)


def test_the_labels_name_the_version_only_when_given() -> None:
    runs = _robot_one_learner()
    assert robot_abort_prefix() == "C11 (emulated, abort at"
    assert [v.claim for v in robot_abort_claims(runs)][1] == C11.format("1.5 N = calibrated")
    assert [v.claim for v in robot_abort_claims(runs, "v1")][1] == \
        C11_V1.format("1.5 N = calibrated")
    summary = {"source": "emulated", "steps": 2000, "steps_to_success": 700}
    assert robot_claims(summary)[0].claim == "C11 (emulated) both pegs in within 1200 steps"
    assert robot_claims(summary, "v1")[0].claim == \
        "C11 (emulated, v1 tasks) both pegs in within 1200 steps"


def test_the_v1_verdicts_come_first_and_tag_v0_beside_them(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    summary = {"source": "emulated", "steps": 2000, "steps_to_success": 700}
    (wb.paths.data / "robot_log_summary.json").write_text(json.dumps(summary))
    wb.write_table("robot_abort_runs", _robot_one_learner())
    alone = [v.claim for v in robot_verdicts(wb)]
    assert alone[0] == "C11 (emulated) both pegs in within 1200 steps"
    assert alone[1:] == [v.claim for v in robot_abort_claims(_robot_one_learner())]
    wb.write_table("robot_abort_runs_v1", _v1_runs())
    claims = [v.claim for v in robot_verdicts(wb)]
    assert claims[:3] == [C11_V1.format(f) for f in ("0.75 N", "1.5 N = calibrated", "3 N")]
    assert claims[3] == "C11 (emulated, v0 tasks) both pegs in within 1200 steps"
    assert claims[4:] == [C11_V0.format(f) for f in ("0.75 N", "1.5 N = calibrated", "3 N")]


def test_results_show_v1_first_with_its_figures_and_first_gradient_step(wb: Workbook) -> None:
    verdicts = [_v(C11_V1.format("1.5 N = calibrated"), "inconclusive"),
                _v(C11_V0.format("1.5 N = calibrated"), "not supported")]
    text = results_robot(_later_ctx(wb, _fig3_runs(selected=False), verdicts,
                                    robot=_robot_one_learner(), robot_v1=_v1_runs()))
    v1, v0 = text.split("\n| Robot experiment")
    assert v1.startswith("| Robot experiment, **emulated** (smoke, v1 tasks): one run, seed 0 |")
    assert "(figures/robot_log_v1.png)" in v1
    assert "(figures/robot_abort_sensitivity_v1.png)" in v1
    assert "- C11 *inconclusive* on the emulation" in v1
    assert v1.endswith("The paper's threshold is not given. The learner's first gradient step: "
                       "by run step 3 on every seed.\n")
    assert v0.startswith(", **emulated** (smoke, v0 tasks): one run, seed 0 |")
    assert "(figures/robot_log.png)" in v0 and "- C11 *not supported* on the emulation" in v0
    assert "first gradient step" not in v0  # the v0 table has no such column
    alone = results_robot(_later_ctx(wb, _fig3_runs(selected=False), robot=_v1_runs()
                                     .drop(columns="first_update_step")))
    assert alone.startswith(ROBOT_HEAD) and "v1" not in alone


def test_a_seed_without_a_gradient_step_is_said_so(wb: Workbook) -> None:
    runs = _v1_runs().assign(first_update_step=[2, -1, 2, 2] * 3)
    text = results_robot(_later_ctx(wb, _fig3_runs(selected=False), robot_v1=runs))
    assert "The learner took no gradient step on some seed." in text
