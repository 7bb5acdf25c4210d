"""The calibration's table and figure (:mod:`pegexplore.experiments.sim_calibration`): the
CSV and each knob against the criteria."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..envs import geometry as G
from ..io import atomic_write_csv

__all__ = ["COLUMNS", "plot_calibration", "read_rows", "write_rows"]

COLUMNS = ("candidate", *G.SIM_KNOBS, "n_changed", "relative_change", "a1", "a1_n",
           "b1_straight", "b1_contact", "b1_n", "r_a", "r_b", "r_n", "a2_a", "a2_b", "a2_n",
           "pass_a1", "pass_a2", "pass_b1", "pass_r", "pass_physical", "pass_all", "selected")
"""Columns of data/sim_calibration.csv."""
_INT = ("n_changed", "a1", "a1_n", "b1_straight", "b1_contact", "b1_n", "r_a", "r_b", "r_n",
        "a2_a", "a2_b", "a2_n")


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """The table's rows (empty when it does not exist yet)."""
    p = Path(path)
    if not p.is_file():
        return []
    with p.open(newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        row: dict[str, Any] = dict(r)
        v0 = G.SIM_VERSIONS["v0"]
        for k in G.SIM_KNOBS:  # a knob added after a row was written: v0's value
            row[k] = float(row[k]) if row.get(k) not in (None, "") else float(getattr(v0, k))
        row["relative_change"] = float(row["relative_change"])
        for k in _INT:
            row[k] = int(row[k])
        for k in COLUMNS:
            if k.startswith("pass_") or k == "selected":
                row[k] = row.get(k) in ("1", "True")  # the CSV writer stores bools as 0/1
        out.append(row)
    return out


def write_rows(path: str | Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write the table atomically (single knobs first, then by candidate)."""
    ordered = sorted(rows, key=lambda r: (r["n_changed"] > 1, r["candidate"]))
    atomic_write_csv(path, [{**r, "selected": bool(r.get("selected", False))} for r in ordered],
                     COLUMNS)


_AXES = {"friction": ("-", 1.0), "hole_width": ("mm", 1e3), "max_force": ("N", 1.0),
          "max_torque": ("N m", 1.0), "servo_coupling": ("0: v0, 1: coupled", 1.0)}
"""Per knob: the axis unit and the factor from SI."""


def plot_calibration(rows: Sequence[dict[str, Any]], stem: str | Path) -> Any:
    """Each knob (one panel) against the criteria: goal-steer's successes of 300 on A and B at
    each screened value (the others at v0), A2's bounds dashed; a value failing A1, B1, R or the
    physical reading is drawn hollow; the selected set (v1) is a vertical line at each of its
    changed values with its own goal-steer rates starred there."""
    import matplotlib.pyplot as plt

    from ..plotting import rc_context, savefig_atomic

    v0 = G.SIM_VERSIONS["v0"]
    chosen = next((r for r in rows if r.get("selected")), None)
    with rc_context():
        fig, axes = plt.subplots(1, len(G.SIM_KNOBS), figsize=(3.2 * len(G.SIM_KNOBS), 3.2),
                                 sharey=True, squeeze=False)
        for ax, knob in zip(axes[0], G.SIM_KNOBS, strict=True):
            mine = sorted((r for r in rows if r["n_changed"] == 0 or (
                r["n_changed"] == 1 and r[knob] != getattr(v0, knob))), key=lambda r: r[knob])
            unit, scale = _AXES[knob]
            for task, color in (("a", "C0"), ("b", "C1")):
                xs = [scale * r[knob] for r in mine]
                ys = [100 * r[f"a2_{task}"] / r["a2_n"] for r in mine]
                ax.plot(xs, ys, color=color, lw=1, label=f"goal-steer, task {task.upper()}")
                for x, y, r in zip(xs, ys, mine, strict=True):
                    other = r["pass_a1"] and r["pass_b1"] and r["pass_r"] and r["pass_physical"]
                    ax.plot(x, y, "o", color=color, mfc=color if other else "none")
            ax.axhline(2, color="C0", ls="--", lw=0.8)
            ax.axhline(1, color="C1", ls="--", lw=0.8)
            ax.axvline(scale * getattr(v0, knob), color="0.6", ls=":", lw=0.8)
            if chosen is not None and chosen[knob] != getattr(v0, knob):
                ax.axvline(scale * chosen[knob], color="k", ls="-", lw=0.6, alpha=0.5)
                for task, color in (("a", "C0"), ("b", "C1")):  # the selected set itself
                    ax.plot(scale * chosen[knob], 100 * chosen[f"a2_{task}"] / chosen["a2_n"],
                            "*", color=color, ms=11, mec="k", mew=0.5)
            ax.set_xlabel(f"{knob} ({unit})")
        axes[0][0].set_ylabel("goal-steer successes (% of 300)")
        axes[0][0].legend(fontsize=7, loc="upper left")
        fig.suptitle("Simulator calibration: each knob alone (dotted: v0; dashed: A2's bounds; "
                     "hollow: fails A1/B1/R/physical; vertical line and stars: v1, all its "
                     "changes at once)", fontsize=8)
        fig.tight_layout()
        savefig_atomic(fig, stem)
    return fig
