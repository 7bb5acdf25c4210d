"""The figures of the screening's selected learner beside the literal one: the health plots
from a hand-made and from the smoke screening table, Fig. 3 with and without selected rows
(the literal ones dashed), and Fig. 4's panel per learner with its C2-C4 labels. The hand-made
tables here are shared with the report's tests (``tests/report/``)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.experiments import screening, screening_plot
from pegexplore.experiments.fig4 import with_condition
from pegexplore.paths import ROOT
from pegexplore.report.claims_later import fig4_claims
from pegexplore.workbook.tables import TEXT_COLUMNS


def _series(episodes: list[int], dead: float, rng: float) -> str:
    n = len(episodes)
    return json.dumps({"episode": episodes, "dead_heads": [dead] * n,
                       "ucb_range": [rng] * n, "ucb_spread": [0.1 * rng] * n,
                       "novelty_ratio": [1.5] * (n - 1) + [None], "mean_range": [rng] * n,
                       "v_bias": [-1.0] * n})


def _screening_runs() -> pd.DataFrame:
    """ours: literal collapsed (3 dead heads, flat UCB), softplus healthy and better; qnet:
    only the literal configuration is healthy."""
    eps = [4, 9, 14, 19, 24, 29, 34, 39]
    rows = []
    configs = [("ours", {"learner.advantage_output": "neg_relu"}, 0, 3, 0.001, 5),
               ("ours", {"learner.advantage_output": "neg_softplus"}, 1, 0, 2.0, 12),
               ("qnet", {"learner.tau": 0.05}, 0, 0, 3.0, 20),
               ("qnet", {"learner.tau": 0.01}, 1, 0, 0.01, 25)]
    for method, point, changes, dead, rng, succ in configs:
        for seed in (100, 101, 102):
            rows.append({"hash": f"{method}{changes}{seed}", "task": "A", "method": method,
                         "seed": seed, "point": json.dumps(point, sort_keys=True),
                         "changes": changes, "successes": succ + seed % 2,
                         "success": "01" * 20, "health_dead_heads": dead,
                         "health_ucb_range": rng, "health_novelty_ratio": 1.5,
                         "health_series": _series(eps, dead, rng)})
    return pd.DataFrame(rows)


def _fig3_runs(selected: bool) -> pd.DataFrame:
    rows = []
    for preset in ("literal", "selected") if selected else ("literal",):
        for method, base in (("ours", 2), ("qnet", 5), ("random", 1)):
            if preset == "selected" and method == "random":
                continue
            for seed in range(3):
                s = base + (6 if preset == "selected" and method == "ours" else 0)
                rows.append({"hash": f"{preset}{method}{seed}", "task": "A", "method": method,
                             "seed": seed, "learner_preset": preset, "point": "{}",
                             "sweep": f"fig3-A-{method}" + ("-selected" if preset ==
                                                             "selected" else ""),
                             "successes": s, "hole_focus": 0.1, "wall_s": 1.0,
                             "success": "1" * s + "0" * (10 - s)})
    df = pd.DataFrame(rows)
    return df if selected else df.drop(columns="learner_preset")


def _fig4_runs(fig3: pd.DataFrame) -> pd.DataFrame:
    """Fig. 4 with both learners: the undisturbed rows are Fig. 3's ours rows; the literal
    learner loses 1 success per condition, the selected one gains 4 under noise."""
    rows = []
    for preset in ("literal", "selected"):
        ours = ex.best_runs(fig3, "A", "ours", preset)
        suffix = "-selected" if preset == "selected" else ""
        for cond, delta in (("undisturbed", 0), ("normal-0.3", 4 if preset == "selected"
                                                 else -1), ("30 deg 1D", -1)):
            for _, r in ours.iterrows():
                s = int(r.successes) + delta
                rows.append({**r.to_dict(), "hash": f"{r.hash}{cond}",
                             "sweep": f"fig4-{cond}{suffix}", "successes": s,
                             "success": "1" * s + "0" * (20 - s)})
    return with_condition(pd.DataFrame(rows))


def test_the_health_plots_draw_from_a_hand_made_table() -> None:
    runs = _screening_runs()
    fig = screening_plot.plot_learner_health(runs)
    axes = fig.axes
    assert len(axes) == 6 * 2  # six measures x (ours, qnet)
    ours_dead = axes[0]
    labels = [line.get_label() for line in ours_dead.get_lines()]
    assert any(lb.startswith("literal (n=3)") for lb in labels)
    assert any(lb.startswith("selected (n=3)") for lb in labels)
    literal = next(line for line in ours_dead.get_lines() if line.get_label().startswith("lit"))
    assert np.allclose(literal.get_ydata(), 3.0) and literal.get_xdata()[0] == 5
    qnet_dead = axes[1]  # qnet's selection is its literal configuration: one line
    assert any("literal = selection" in line.get_label() for line in qnet_dead.get_lines())
    measures = [ax.get_ylabel() for ax in axes[::2]]
    scales = {m: axes[2 * i].get_yscale() for i, m in enumerate(measures)}
    assert scales["novelty_ratio"] == "log" and scales["ucb_range"] == "symlog"
    assert scales["dead_heads"] == "linear"
    fig2 = screening_plot.plot_screening(runs)
    assert len(fig2.axes) == 4
    assert fig2.axes[2].get_yscale() == "symlog" and fig2.axes[2].get_ylim()[0] == 0


def test_the_health_plot_draws_the_smoke_screening_table() -> None:
    path = ROOT / "build" / "smoke" / "data" / "screening_runs.csv"
    if not path.is_file():
        pytest.skip("no smoke screening table (pegexplore screen --set profile=smoke)")
    runs = pd.read_csv(path, dtype=TEXT_COLUMNS)
    assert screening_plot.plot_learner_health(runs).axes
    assert screening_plot.plot_screening(runs).axes


def test_fig3_draws_the_selected_rows_with_the_literal_ones_dashed() -> None:
    fig = ex.plot_fig3(_fig3_runs(selected=True))
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "ours selected (n=3)" in labels and "ours literal (n=3)" in labels
    assert "random (n=3)" not in labels and "random literal (n=3)" in labels
    dashed = [line for line in fig.axes[0].get_lines() if line.get_label() == "ours literal (n=3)"]
    assert dashed[0].get_linestyle() == "--"
    best = ex.best_configs(_fig3_runs(selected=True))
    assert len(best) == 5 and set(best["learner_preset"]) == {"literal", "selected"}
    assert ex.best_runs(_fig3_runs(selected=True), "A", "ours", "selected")["successes"].iloc[0] \
        == 8
    assert ex.best_runs(_fig3_runs(selected=True), "A", "ours")["successes"].iloc[0] == 2


def test_fig3_v1_draws_ours_at_the_v0_selection_dotted_beside_its_v1_selection() -> None:
    runs = _fig3_runs(selected=True)
    old = runs[(runs.method == "ours") & (runs.learner_preset == "selected")]
    old = old.assign(hash=old.hash + "v0", successes=4, success="1" * 4 + "0" * 6,
                     sweep="fig3v1-A-ours-v0selection", selection="v0")
    fig = ex.plot_fig3_v1(runs, old)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    assert lines["ours v0 selection (n=3)"].get_linestyle() == ":"
    assert lines["ours v0 selection (n=3)"].get_ydata()[-1] == 4
    assert lines["ours selected (n=3)"].get_ydata()[-1] == 8
    assert "qnet v0 selection (n=3)" not in lines  # only the methods it holds
    plain = [line.get_label() for line in ex.plot_fig3_v1(runs).axes[0].get_lines()]
    assert plain == [k for k in lines if "v0 selection" not in k]


def test_fig3_without_selected_rows_is_drawn_as_before() -> None:
    fig = ex.plot_fig3(_fig3_runs(selected=False))
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert labels[:3] == ["ours (n=3)", "qnet (n=3)", "random (n=3)"]


def test_fig4_with_selected_rows_has_a_panel_per_learner_and_judges_both() -> None:
    fig3 = _fig3_runs(selected=True)
    fig4 = _fig4_runs(fig3)
    assert set(fig4.condition) == {"undisturbed", "normal-0.3", "30 deg 1D"}
    assert ex.fig4_presets(fig4) == ["selected", "literal"]
    fig = ex.plot_fig4(fig4, fig3)
    assert len(fig.axes) == 2
    assert [ax.get_title() for ax in fig.axes] == [
        "Task A: corrupted steering function (selected learner)",
        "Task A: corrupted steering function (literal learner)"]
    summary = ex.fig4_summary(fig4)
    assert summary.loc[("selected", "normal-0.3"), "mean"] == 12
    assert summary.loc[("literal", "normal-0.3"), "mean"] == 1
    claims = {v.claim: v for v in fig4_claims(fig4, fig3, {"qnet": screening.NO_HEALTHY})}
    sel = claims["C2 normal-0.3 does not hurt (vs undisturbed)"]
    lit = claims["C2 normal-0.3 (literal equations) does not hurt (vs undisturbed)"]
    assert sel.effect == pytest.approx(4) and lit.effect == pytest.approx(-1)
    c4 = claims["C4 normal-0.3 beats the best baseline (qnet)"]
    assert c4.effect == pytest.approx(12 - 5)  # against qnet's literal rows (no selection)
    assert "qnet: " + screening.NO_HEALTHY in c4.detail
    assert "C4 normal-0.3 (literal equations) beats the best baseline (qnet)" in claims


def test_fig4_without_selected_rows_keeps_its_labels() -> None:
    fig3 = _fig3_runs(selected=True)
    fig4 = _fig4_runs(fig3)
    literal = fig4[fig4.learner_preset == "literal"].drop(columns="learner_preset")
    fig = ex.plot_fig4(with_condition(literal), fig3)
    assert len(fig.axes) == 1
    assert list(ex.fig4_summary(with_condition(literal)).index) == \
        ["undisturbed", "normal-0.3", "30 deg 1D"]
    claims = [v.claim for v in fig4_claims(with_condition(literal), fig3)]
    assert "C2 normal-0.3 does not hurt (vs undisturbed)" in claims
    assert not any("literal equations" in c for c in claims)
