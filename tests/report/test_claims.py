"""The claims (:mod:`pegexplore.report.claims`) judged from small hand-made compact tables by
the stated rule: `evaluate_claims` follows the data, `pending_claims` lists the tables a profile
has not written, `verdicts_for` gives a notebook's rows."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import pytest

from pegexplore.report.claims import evaluate_claims, pending_claims, verdicts_for
from pegexplore.report.results import write_report
from pegexplore.workbook.session import Workbook


def _fig3(task: str, method: str, successes: list[int], focus: float, n_ep: int = 10) -> list:
    rows = []
    for seed, s in enumerate(successes):
        rows.append({"hash": f"{task}{method}{seed}", "task": task, "method": method,
                     "seed": seed, "sweep": f"fig3-{task}-{method}", "point": "{}",
                     "successes": s, "hole_focus": focus + 0.01 * seed, "wall_s": 1.0,
                     "random_episodes": 2, "success": "1" * s + "0" * (n_ep - s)})
    return rows


def _fig5(task: str, variant: str, success: str, offset: int = 0) -> list:
    return [{"hash": f"{task}{variant}{seed}", "task": task, "variant": variant, "seed": seed,
             "offset_episodes": offset, "eval_episode": "0 10 20 30",
             "eval_success": success, "final_success_rate": float(success[-1]),
             "sweep": f"fig5-{task}-{variant}"} for seed in range(5)]


def _write(wb: Workbook) -> None:
    fig3 = []
    for task in ("A", "B"):
        fig3 += _fig3(task, "ours", [8, 9, 7, 8, 9], 0.3)
        fig3 += _fig3(task, "qnet", [1, 2, 1, 0, 2], 0.1)
        fig3 += _fig3(task, "ucb-greedy", [8, 9, 7, 8, 9], 0.3)  # a tie: inconclusive
    wb.write_table("fig3_runs", pd.DataFrame(fig3))
    fig4 = []
    for cond, succ in (("undisturbed", [8, 9, 7, 8, 9]), ("normal-0.3", [8, 9, 7, 9, 8]),
                       ("30 deg 3D", [0, 1, 0, 1, 0])):
        for r in _fig3("A", "ours", succ, 0.3):
            fig4.append({**r, "hash": r["hash"] + cond, "sweep": f"fig4-{cond}"})
    wb.write_table("fig4_runs", pd.DataFrame(fig4))
    fig5 = []
    for task in ("A", "B"):
        fig5 += _fig5(task, "scratch normal_0.2", "0000")
        fig5 += _fig5(task, "ddpgfd", "0111" if task == "A" else "1111")
        fig5 += _fig5(task, "bc", "0")
    wb.write_table("fig5_runs", pd.DataFrame(fig5))
    (wb.paths.data / "robot_log_summary.json").write_text(json.dumps(
        {"source": "emulated", "steps": 2000, "steps_to_success": 900}))


def _abort_rows(scale: float, first_steps: list[int]) -> list:
    return [{"hash": f"r{scale}{seed}", "seed": seed, "sweep": f"robot-abort-x{scale:g}",
             "abort_scale": scale, "force_threshold_n": 1.5 * scale, "successes": int(f >= 0),
             "first_success_step": f, "aborted_actions": 10, "steps": 1000,
             "success": "1" if f >= 0 else "0"} for seed, f in enumerate(first_steps)]


def _selected(rows: list) -> list:
    return [{**r, "hash": r["hash"] + "sel", "sweep": r["sweep"] + "-selected",
             "learner_preset": "selected"} for r in rows]


def _constant_tables(wb: Workbook) -> None:
    """Tables with the same value on every seed (degenerate CIs: each verdict is exact).
    Task A: ours 20 of 30, qnet 5, ucb-greedy 15 (the best baseline); undisturbed = ours."""
    fig3 = (_fig3("A", "ours", [20] * 5, 0.3, 30) + _fig3("A", "qnet", [5] * 5, 0.1, 30)
            + _fig3("A", "ucb-greedy", [15] * 5, 0.2, 30))
    wb.write_table("fig3_runs", pd.DataFrame(fig3))
    fig4 = []
    for cond, succ in (("undisturbed", 20), ("5 deg 1D", 19), ("10 deg 1D", 19),
                       ("30 deg 1D", 12), ("10 deg 3D", 19), ("30 deg 3D", 10)):
        for r in _fig3("A", "ours", [succ] * 5, 0.3, 30):
            fig4.append({**r, "hash": r["hash"] + cond, "sweep": f"fig4-{cond}"})
    wb.write_table("fig4_runs", pd.DataFrame(fig4))
    design = []
    for sweep, succ in (("c9-bhat-same", 12), ("c10-300", 21), ("c10-1000", 23)):
        design += [{**r, "hash": r["hash"] + sweep, "sweep": sweep}
                   for r in _fig3("A", "ours", [succ] * 5, 0.3, 30)]
    wb.write_table("fig3_design", pd.DataFrame(design))
    fig5 = (_fig5("A", "scratch normal_0.2", "0000") + _fig5("A", "scratch ou_0.2", "0011")
            + _fig5("A", "ddpgfd", "0111") + _fig5("A", "ddpgfd no-success", "0111")
            + _fig5("A", "bc", "0"))
    wb.write_table("fig5_runs", pd.DataFrame(fig5))


COLUMNS = ["claim", "verdict", "effect", "95% CI", "n", "detail"]


PENDING_DETAIL = "the table it is judged on is not written yet"


DESIGN_LINE = ("C9, C10 (design ablations): `fig3_design.csv` not written yet "
               "(notebook `01_ablation`)")


ABORT_LINE = ("C11 over seeds per abort threshold: `robot_abort_runs.csv` not written yet "
              "(notebook `04_robot_log`)")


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
    return wb, evaluate_claims(wb)


def _rows_of(claims: pd.DataFrame, ids: Sequence[str]) -> pd.DataFrame:
    """The rows of ``claims`` whose first word is one of ``ids``, in the order of ``ids``."""
    first = [c.split()[0] for c in claims["claim"]]
    order = [i for c in ids for i, f in enumerate(first) if f == c]
    return claims.iloc[order].drop(columns="_verdict").reset_index(drop=True)


def test_claims_follow_the_data(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    claims = evaluate_claims(wb).set_index("claim")["verdict"]
    assert claims["C1 task A: ours > qnet (successful episodes)"] == "supported"
    assert claims["C1 task A: ours > ucb-greedy (successful episodes)"] == "inconclusive"
    assert claims["C2 normal-0.3 does not hurt (vs undisturbed)"] == "supported"
    assert claims["C3 30 deg 3D lowers performance (vs undisturbed)"] == "supported"
    assert claims["C4 normal-0.3 beats the best baseline (ucb-greedy)"] == "inconclusive"
    assert claims["C8 task A: behaviour cloning fails (final success rate < 0.1)"] == "supported"
    assert claims["C11 (emulated) both pegs in within 1200 steps"] == "supported"
    c5 = [c for c in claims.index if c.startswith("C5 task A")]
    assert c5 and all(claims[c] == "supported" for c in c5)
    c6 = [c for c in claims.index if c.startswith("C6")]
    assert claims[c6[0]] == "supported"  # the success AUC gain is 1.0 on B, 2/3 on A
    md = write_report(wb, evaluate_claims(wb), notebook="05_replication_report")
    assert "| C1 task A: ours > qnet" in md
    assert (wb.paths.figures / "replication_report.md").is_file()


def test_reversed_data_gives_not_supported(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    fig3 = wb.read_table("fig3_runs")
    swap = {"ours": "qnet", "qnet": "ours"}
    fig3["method"] = fig3["method"].map(lambda m: swap.get(m, m))
    wb.write_table("fig3_runs", fig3)
    claims = evaluate_claims(wb).set_index("claim")["verdict"]
    assert claims["C1 task A: ours > qnet (successful episodes)"] == "not supported"


def test_c11_over_seeds_per_abort_threshold(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    rows = (_abort_rows(1.0, [-1, -1, 5000, -1, -1, 3000])  # no seed within 1200 steps
            + _abort_rows(4.0, [600, 900, 1100, 800, 1000, 700])  # every seed within
            + _abort_rows(2.0, [600, -1, 1100, 5000, 1000, -1]))  # half of them
    wb.write_table("robot_abort_runs", pd.DataFrame(rows))
    claims = evaluate_claims(wb).set_index("claim")
    key = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps " \
          "(share of seeds)"
    assert claims.loc[key.format("1.5 N = calibrated"), "verdict"] == "not supported"
    assert claims.loc[key.format("6 N"), "verdict"] == "supported"
    assert claims.loc[key.format("3 N"), "verdict"] == "inconclusive"
    assert float(claims.loc[key.format("3 N"), "effect"]) == 0.5


def test_a_partly_run_profile_is_judged_on_what_it_has(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    for name in ("fig4_runs.csv", "fig5_runs.csv", "robot_log_summary.json"):
        (wb.paths.data / name).unlink()
    claims = evaluate_claims(wb)
    assert {c.split()[0] for c in claims["claim"]} == {"C1", "C12"}
    pending = pending_claims(wb)
    assert [p.split(":")[0] for p in pending] == [
        "C9, C10 (design ablations)", "C2-C4 (Fig. 4)", "C5-C8 (Fig. 5)",
        "C11 (one emulated run)", "C11 over seeds per abort threshold"]
    md = write_report(wb, claims, notebook="05_replication_report")
    assert "**Not yet judged**" in md and "`fig4_runs.csv` not written yet" in md
    assert "5 groups of claims not yet judged" in md


def test_c1_and_c12_are_judged_on_the_selected_rows_with_the_literal_ones_kept(
        tmp_path, plant_selection) -> None:
    # literal: ours loses to qnet; selected (task A only): ours wins; ucb-greedy has no
    # selected rows (its selection is the literal configuration): its literal rows stand in
    plant_selection({"ours": {"tau": 0.01}, "qnet": {"tau": 0.01}})
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    fig3 = wb.fig3_runs()
    fig3 = fig3[fig3.method != "ours"]
    lit = []
    for task in ("A", "B"):
        lit += _fig3(task, "ours", [0, 0, 1, 0, 0], 0.05)
    sel = _selected(_fig3("A", "ours", [9, 9, 8, 9, 9], 0.4) + _fig3("A", "qnet", [1, 2, 1, 0, 2],
                                                                      0.1))
    wb.write_table("fig3_runs", pd.concat([fig3, pd.DataFrame(lit + sel)], ignore_index=True))
    claims = evaluate_claims(wb).set_index("claim")
    v = claims["verdict"]
    assert v["C1 task A: ours > qnet (successful episodes)"] == "supported"
    assert v["C1 task A (literal equations): ours > qnet (successful episodes)"] == \
        "not supported"
    # selected ours (mean 8.8) against ucb-greedy's literal rows (mean 8.2)
    assert claims.loc["C1 task A: ours > ucb-greedy (successful episodes)", "effect"] == "0.6"
    assert v["C12 task A: ours visits near the holes more than qnet (share of visited "
             "states)"] == "supported"
    # task B has no selected rows: only its literal rows, tagged as such
    assert "C1 task B (literal equations): ours > qnet (successful episodes)" in v.index
    assert "C1 task B: ours > qnet (successful episodes)" not in v.index
    assert "Fig. 4 is not rerun" in claims.loc["C4 normal-0.3 beats the best baseline "
                                                "(ucb-greedy)", "detail"]


def test_without_selected_rows_the_labels_are_those_of_the_literal_table(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    claims = evaluate_claims(wb)
    assert not any("literal equations" in c for c in claims["claim"])
    assert not any("Fig. 4 is not rerun" in d for d in claims["detail"])


def test_a_method_without_a_healthy_configuration_carries_the_label(
        tmp_path, plant_selection) -> None:
    plant_selection({"ours": {}, "qnet": {"tau": 0.01}},
                    labels={"ours": "no healthy configuration"})
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    fig3 = wb.fig3_runs()
    sel = _selected(_fig3("A", "qnet", [5, 6, 5, 6, 5], 0.1))
    wb.write_table("fig3_runs", pd.concat([fig3, pd.DataFrame(sel)], ignore_index=True))
    claims = evaluate_claims(wb).set_index("claim")
    row = claims.loc["C1 task A: ours > qnet (successful episodes)"]
    assert "ours: no healthy configuration" in row["detail"]
    assert "no healthy" not in claims.loc["C1 task A (literal equations): ours > qnet "
                                          "(successful episodes)", "detail"]


def test_c3_tolerates_rotations_up_to_10_deg_1d_and_c4_leaves_out_30_deg_3d(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _constant_tables(wb)
    claims = evaluate_claims(wb).set_index("claim")
    c3 = claims[claims.index.str.startswith("C3")]
    tolerated = {c.split(" is tolerated")[0][3:] for c in c3.index if "is tolerated" in c}
    lowers = {c.split(" lowers")[0][3:] for c in c3.index if "lowers performance" in c}
    assert tolerated == {"5 deg 1D", "10 deg 1D"}  # the boundary: <= 10 deg, 1D only
    assert lowers == {"30 deg 1D", "10 deg 3D", "30 deg 3D"}
    # tolerated = does not hurt by more than 10% of the undisturbed mean (20): -1 passes
    for cond in tolerated:
        row = claims.loc[f"C3 {cond} is tolerated (vs undisturbed)"]
        assert row["verdict"] == "supported" and float(row["effect"]) == -1.0
        assert row["detail"].startswith("effect > -2;")
    for cond in lowers:
        row = claims.loc[f"C3 {cond} lowers performance (vs undisturbed)"]
        assert row["verdict"] == "supported" and row["detail"].startswith("effect < 0;")
    c4 = {c[3:].split(" beats")[0]: claims.loc[c, "verdict"] for c in claims.index
          if c.startswith("C4")}
    assert c4 == {"5 deg 1D": "supported", "10 deg 1D": "supported",
                  "30 deg 1D": "not supported", "10 deg 3D": "supported"}  # no 30 deg 3D
    assert all("best baseline (ucb-greedy)" in c for c in claims.index if c.startswith("C4"))


def test_c9_c10_and_c7_follow_the_data(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _constant_tables(wb)
    claims = evaluate_claims(wb).set_index("claim")
    c9 = claims.loc["C9 bhat = b lowers performance (task A)"]
    assert c9["verdict"] == "supported" and float(c9["effect"]) == -8.0
    # C10: "does not improve" = the gain stays below +10% of ours' mean (20): +1 yes, +3 no
    c10 = "C10 {} sampled actions do not improve on 100 (task A)"
    assert claims.loc[c10.format(300), "verdict"] == "supported"
    assert claims.loc[c10.format(1000), "verdict"] == "not supported"
    assert claims.loc[c10.format(300), "detail"].startswith("effect < 2;")
    # C7 compares the data without successes with the best DDPG from scratch (ou_0.2 here)
    c7 = claims.loc["C7 task A: data without successes still beats DDPG ou_0.2 (success AUC)"]
    assert c7["verdict"] == "supported"
    assert float(c7["effect"]) == pytest.approx(2 / 3 - 1 / 3, abs=1e-3)
    fig5 = wb.read_table("fig5_runs")
    fig5.loc[fig5.variant == "ddpgfd no-success", "eval_success"] = "0001"
    wb.write_table("fig5_runs", fig5)
    claims = evaluate_claims(wb).set_index("claim")
    assert claims.loc["C7 task A: data without successes still beats DDPG ou_0.2 "
                      "(success AUC)", "verdict"] == "not supported"


def test_verdicts_for_gives_the_requested_claims_in_order_once(judged) -> None:
    """Rows of the requested ids in the requested order (repeats dropped; C1 is not C12),
    then one "not yet judged" row per id without a verdict; a fresh index, the report's
    columns without `_verdict`, no NaN."""
    wb, claims = judged
    out = verdicts_for(wb, ["C3", "C1", "C9", "C3", "C11", "C10"])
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
    out = verdicts_for(wb, ("C8", "C2"))
    pd.testing.assert_frame_equal(out, _rows_of(claims, ["C8", "C2"]))


def test_verdicts_for_only_missing_ids_lists_them_in_order(judged) -> None:
    """Ids none of which is judged yet: one row each, in the requested order."""
    wb, _ = judged
    out = verdicts_for(wb, ["C10", "C9", "C10"])
    assert out[["claim", "verdict", "detail"]].to_dict("records") == [
        {"claim": c, "verdict": "not yet judged", "detail": PENDING_DETAIL}
        for c in ("C10", "C9")]
    # the columns of a judged table, empty where nothing is judged (a notebook's table keeps
    # its shape before and after the runs)
    assert list(out.columns) == list(verdicts_for(wb, ["C1"]).columns)
    assert (out.drop(columns=["claim", "verdict", "detail"]) == "").all().all()
    assert list(verdicts_for(wb, []).columns) == list(out.columns)


def test_pending_claims_lists_only_the_missing_tables(judged) -> None:
    """The smoke workbook lacks the design and abort tables: their two lines, in order."""
    wb, _ = judged
    assert pending_claims(wb) == [DESIGN_LINE, ABORT_LINE]


@pytest.mark.parametrize(("design_ablations", "tasks", "listed"), [
    (True, ("A", "B"), True), (False, ("A", "B"), False), (True, ("B",), False),
    (False, ("B",), False)])
def test_pending_claims_asks_for_design_ablations_only_when_the_profile_runs_them(
        tmp_path: Path, design_ablations: bool, tasks: tuple[str, ...], listed: bool) -> None:
    """The design table is pending only for a profile with design ablations and task A."""
    wb = _workbook(tmp_path, design_ablations=design_ablations, tasks=tasks)
    assert pending_claims(wb) == [DESIGN_LINE] * listed + [ABORT_LINE]
