"""The replication report judges claims from the compact tables by the stated rule."""

from __future__ import annotations

import json

import pandas as pd

from pegexplore import report
from pegexplore.workbook import Workbook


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


def test_claims_follow_the_data(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    claims = report.evaluate_claims(wb).set_index("claim")["verdict"]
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
    md = report.write_report(wb, report.evaluate_claims(wb), notebook="05_replication_report")
    assert "| C1 task A: ours > qnet" in md
    assert (wb.paths.figures / "replication_report.md").is_file()


def test_reversed_data_gives_not_supported(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    fig3 = wb.read_table("fig3_runs")
    swap = {"ours": "qnet", "qnet": "ours"}
    fig3["method"] = fig3["method"].map(lambda m: swap.get(m, m))
    wb.write_table("fig3_runs", fig3)
    claims = report.evaluate_claims(wb).set_index("claim")["verdict"]
    assert claims["C1 task A: ours > qnet (successful episodes)"] == "not supported"


def _abort_rows(scale: float, first_steps: list[int]) -> list:
    return [{"hash": f"r{scale}{seed}", "seed": seed, "sweep": f"robot-abort-x{scale:g}",
             "abort_scale": scale, "force_threshold_n": 1.5 * scale, "successes": int(f >= 0),
             "first_success_step": f, "aborted_actions": 10, "steps": 1000,
             "success": "1" if f >= 0 else "0"} for seed, f in enumerate(first_steps)]


def test_c11_over_seeds_per_abort_threshold(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    rows = (_abort_rows(1.0, [-1, -1, 5000, -1, -1, 3000])  # no seed within 1200 steps
            + _abort_rows(4.0, [600, 900, 1100, 800, 1000, 700])  # every seed within
            + _abort_rows(2.0, [600, -1, 1100, 5000, 1000, -1]))  # half of them
    wb.write_table("robot_abort_runs", pd.DataFrame(rows))
    claims = report.evaluate_claims(wb).set_index("claim")
    key = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps " \
          "(share of seeds)"
    assert claims.loc[key.format("1.5 N = calibrated"), "verdict"] == "not supported"
    assert claims.loc[key.format("6 N"), "verdict"] == "supported"
    assert claims.loc[key.format("3 N"), "verdict"] == "inconclusive"
    assert float(claims.loc[key.format("3 N"), "effect"]) == 0.5


def test_robot_abort_table_counts_runs_without_success_as_never(tmp_path) -> None:
    from pegexplore import experiments as ex

    runs = pd.DataFrame(_abort_rows(1.0, [-1, 2000, -1]) + _abort_rows(2.0, [500, 700, -1]))
    table = ex.robot_abort_table(runs).set_index("force threshold (N)")
    assert table.loc[1.5, "share with both pegs in by 1200 steps"] == 0.0
    assert pd.isna(table.loc[1.5, "median steps to first success"])  # 2 of 3 never succeed
    assert table.loc[3.0, "share with both pegs in by 1200 steps"] == 2 / 3
    assert table.loc[3.0, "median steps to first success"] == 700
    assert table.loc[3.0, "aborted actions (share)"] == 0.01


def test_a_partly_run_profile_is_judged_on_what_it_has(tmp_path) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    _write(wb)
    for name in ("fig4_runs.csv", "fig5_runs.csv", "robot_log_summary.json"):
        (wb.paths.data / name).unlink()
    claims = report.evaluate_claims(wb)
    assert {c.split()[0] for c in claims["claim"]} == {"C1", "C12"}
    pending = report.pending_claims(wb)
    assert [p.split(":")[0] for p in pending] == [
        "C9, C10 (design ablations)", "C2-C4 (Fig. 4)", "C5-C8 (Fig. 5)",
        "C11 (one emulated run)", "C11 over seeds per abort threshold"]
    md = report.write_report(wb, claims, notebook="05_replication_report")
    assert "**Not yet judged**" in md and "`fig4_runs.csv` not written yet" in md
    assert "5 groups of claims not yet judged" in md
