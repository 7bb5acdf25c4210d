"""The report's Fig. 5 on v1: C5-C8 judged on the v1 table first, the v0 rows beside them
tagged as Fig. 3's; SAC described as a reference, never judged; without a v1 table the labels
of before."""

from __future__ import annotations

import pandas as pd

from pegexplore import report
from pegexplore.report.claims import evaluate_claims
from pegexplore.report.context import ResultsContext
from pegexplore.report.results_fig5 import results_fig5
from pegexplore.workbook.session import Workbook


def _fig3() -> pd.DataFrame:
    rows = [{"hash": f"h{t}{m}{s}", "task": t, "method": m, "seed": s, "episodes": 10,
             "random_episodes": 2, "successes": n + s, "success": "0" * 10, "hole_focus": 0.1,
             "wall_s": 1.0, "sweep": f"fig3-{t}-{m}", "point": "{}", "learner_preset": "literal"}
            for t in ("A", "B") for m, n in (("ours", 5), ("goal-steer", 2)) for s in range(3)]
    return pd.DataFrame(rows)


def _fig5(version: str, sac: bool) -> pd.DataFrame:
    eps = list(range(0, 101, 10))
    rows = []
    for task in ("A", "B"):
        for variant, first in (("scratch normal_0.2", 80), ("ddpgfd", 30), ("bc", 999),
                               *((("sac", 50),) if sac else ())):
            for s in range(3):
                ok = "".join("1" if e >= first + s else "0" for e in eps)
                rows.append({"hash": f"{version}{task}{variant}{s}", "task": task,
                             "variant": variant, "seed": s, "learner_preset": "literal",
                             "offset_episodes": 0, "eval_episode": " ".join(map(str, eps)),
                             "eval_success": ok, "final_success_rate": float(ok[-1]),
                             "wall_s": 1.0, "sweep": f"fig5-{task}-{variant}"})
    return pd.DataFrame(rows)


def _wb(tmp_path, v1: bool) -> Workbook:
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", _fig3())
    wb.write_table("fig5_runs", _fig5("v0", sac=False))
    if v1:
        wb.write_table("fig3_v1_runs", _fig3().assign(hash=lambda d: "v1" + d.hash))
        wb.write_table("fig5_v1_runs", _fig5("v1", sac=True))
    return wb


def test_without_a_v1_table_the_fig5_claims_keep_their_labels(tmp_path) -> None:
    claims = evaluate_claims(_wb(tmp_path, v1=False)).claim.tolist()
    assert "C8 task A: behaviour cloning fails (final success rate < 0.1)" in claims
    assert not any("v1" in c or "v0" in c for c in claims if c[:2] in ("C5", "C6", "C8"))


def test_the_fig5_claims_are_judged_on_v1_first_with_v0_beside(tmp_path) -> None:
    wb = _wb(tmp_path, v1=True)
    claims = evaluate_claims(wb)
    c8 = [c for c in claims.claim if c.startswith("C8 task A")]
    assert c8 == ["C8 task A (v1 tasks): behaviour cloning fails (final success rate < 0.1)",
                  "C8 task A (v0 tasks: steering to the goal solves 30% of A): behaviour "
                  "cloning fails (final success rate < 0.1)"]
    assert [c[:16] for c in claims.claim if c.startswith("C6")] == \
        ["C6 (v1 tasks) th", "C6 (v0 tasks) th"]
    assert not any("sac" in c.lower() for c in claims.claim)
    md = results_fig5(ResultsContext.load(wb, claims))
    v1, v0 = md.index("Fig. 5 on the v1 tasks"), md.index("Fig. 5 on the v0 tasks")
    assert v1 < v0 and "figures/fig5_policy_learning_v1.png" in md[:v0]
    # both blocks find their own verdicts under the untagged labels
    assert md[:v0].count("C8 task A *") == 1 and md[v0:].count("C8 task A *") == 1
    assert md[:v0].count("C5 task A: DDPGfD - DDPG from scratch") == 1
    sac = "SAC (SB3) from scratch, not in the paper, as a reference: on A success AUC"
    assert sac in md[:v0] and "SAC" not in md[v0:]
    assert "| SAC (SB3) from scratch, not in the paper (reference, no verdict) |" in md[:v0]
    assert "`fig5_v1_runs.csv` not written yet" not in report.write_report(
        wb, claims, "05_replication_report")


def test_fig5_on_v1_is_pending_only_once_its_fig3_table_is_there(tmp_path) -> None:
    from pegexplore.report.claims import pending_claims

    line = "C5-C8 on v1 (Fig. 5): `fig5_v1_runs.csv` not written yet (notebook " \
           "`03_policy_learning`)"
    wb = _wb(tmp_path, v1=False)
    assert line not in pending_claims(wb)
    wb.write_table("fig3_v1_runs", _fig3())
    assert line in pending_claims(wb)
