"""The simulator calibration (docs/calibration.md): screen candidate physical parameters on the
learner-free controls, apply the pre-registered selection rule, write the table and figure.

Criteria per candidate (:func:`measure`, episodes from :mod:`pegexplore.exploration.difficulty`):

- A1: task A, aligned pose, straight steering inserts without touching before the mouths in
  >= 19 of 20 (resets :data:`ALIGNED_RESETS`);
- A2: ``goal-steer`` succeeds in <= 6 of 300 on A and <= 3 of 300 on B (:data:`A2_RESETS`);
- B1: task B, aligned pose: straight steering <= 1 of 20, the contact script >= 18 of 20;
- R: uniform random actions: 0 of 100 on each task (:data:`RANDOM_RESETS`);
- physical: every value inside its knob's plausible range (:data:`RANGES`).

Stages: ``single`` (each knob's candidates with the others at v0), then ``combined`` (every
combination of the knobs that move A2, :func:`combinations`), then Amendment 1's candidates
(:data:`AMENDMENT_1`, the coupled servo). Rows already in the table (same
knob values) are reused, so an interrupted screening resumes where it stopped.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Literal

from ..config import Config, require
from ..envs import geometry as G
from ..exploration.difficulty import aligned_episode, control_episode
from .sim_calibration_io import write_rows

__all__ = [
    "A2_RESETS",
    "ALIGNED_RESETS",
    "AMENDMENT_1",
    "CANDIDATES",
    "RANDOM_RESETS",
    "RANGES",
    "combinations",
    "measure_candidate",
    "passes",
    "select",
]

ALIGNED_RESETS = range(9000, 9020)
"""Reset seeds of A1 and B1 (20)."""
A2_RESETS = range(8000, 8300)
"""Reset seeds of A2 (300 per task)."""
RANDOM_RESETS = range(9100, 9200)
"""Reset seeds of R (100 per task)."""
A2_MAX = {"A": 6, "B": 3}
"""A2: most goal-steer successes of 300 (2% on A, 1% on B)."""

CANDIDATES: dict[str, tuple[float, ...]] = {
    "max_torque": (0.075, 0.0375, 0.02),
    "hole_width": (0.0084, 0.0083, 0.0082),
    "friction": (0.25, 0.6),
    "max_force": (1.5, 6.0),
}
"""The pre-registered candidate values of each knob (docs/calibration.md), in the order they
are screened (the knob the trace of v0's successes points to first)."""
AMENDMENT_1: tuple[dict[str, float], ...] = (
    {"servo_coupling": 1.0},
    *({"servo_coupling": 1.0, "hole_width": w} for w in CANDIDATES["hole_width"]),
)
"""Amendment 1's candidates (docs/calibration.md, fixed before their runs): the coupled servo
alone and with each candidate of the clearance, the one earlier knob that moved A2."""
RANGES: dict[str, tuple[float, float]] = {
    "friction": (0.12, 0.7),
    "hole_width": (G.PEG_WIDTH + 0.0001, G.PEG_WIDTH + 0.0006),
    "max_force": (1.0, 10.0),
    "max_torque": (0.02, 0.15),
    "servo_coupling": (0.0, 1.0),
}
"""Plausible range of each knob for 3D-printed PLA parts moved by a position-controlled arm
(sources in docs/calibration.md and geometry.py's table)."""
COMBINED_MAX = 36
"""Most combinations screened before each knob is cut to its two best candidates."""

TABLE = Path("data/sim_calibration.csv")
FIGURE = Path("docs/sim_calibration")
"""The figure's stem: beside docs/calibration.md until it is in the figure registry
(:mod:`pegexplore.workbook.figures`, which needs a make target and the figure index)."""


def relative_change(changes: dict[str, float]) -> float:
    """Sum over the changed knobs of |new - v0| / v0 (|new - v0| for a knob whose v0 value is
    0, the coupled servo's switch: it counts as 1)."""
    v0 = G.SIM_VERSIONS["v0"]
    return sum(abs(v - getattr(v0, k)) / (abs(getattr(v0, k)) or 1.0)
               for k, v in changes.items())


def measure_candidate(changes: dict[str, float], a2_resets: Sequence[int] = A2_RESETS,
                      progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Every criterion's count on the candidate v0 + ``changes`` (the table's row)."""
    sim = dict(changes)
    tick = progress or (lambda n: None)

    def count(episodes: Iterable[Any]) -> int:
        n = 0
        for e in episodes:
            n += int(e.success)
            tick(1)
        return n

    a1 = 0
    for s in ALIGNED_RESETS:
        e = aligned_episode("A", s, "straight", sim=sim)
        a1 += int(e.success and not e.touched_before_mouth)
        tick(1)
    row: dict[str, Any] = {
        "candidate": json.dumps(changes, sort_keys=True),
        **{k: changes.get(k, getattr(G.SIM_VERSIONS["v0"], k)) for k in G.SIM_KNOBS},
        "n_changed": len(changes), "relative_change": relative_change(changes),
        "a1": a1, "a1_n": len(ALIGNED_RESETS),
        "b1_straight": count(aligned_episode("B", s, "straight", sim=sim)
                             for s in ALIGNED_RESETS),
        "b1_contact": count(aligned_episode("B", s, "contact", sim=sim) for s in ALIGNED_RESETS),
        "b1_n": len(ALIGNED_RESETS),
        "r_a": count(control_episode("A", s, "random", sim=sim) for s in RANDOM_RESETS),
        "r_b": count(control_episode("B", s, "random", sim=sim) for s in RANDOM_RESETS),
        "r_n": len(RANDOM_RESETS),
        "a2_a": count(control_episode("A", s, "goal-steer", sim=sim) for s in a2_resets),
        "a2_b": count(control_episode("B", s, "goal-steer", sim=sim) for s in a2_resets),
        "a2_n": len(a2_resets),
    }
    return {**row, **passes(row)}


def episodes_per_candidate(a2_n: int = len(A2_RESETS)) -> int:
    """Episodes :func:`measure_candidate` runs per candidate."""
    return 3 * len(ALIGNED_RESETS) + 2 * len(RANDOM_RESETS) + 2 * a2_n


def passes(row: dict[str, Any]) -> dict[str, bool]:
    """Each criterion's pass/fail for a row of counts (A2's bounds scale with ``a2_n``)."""
    scale = row["a2_n"] / len(A2_RESETS)
    physical = all(RANGES[k][0] <= row[k] <= RANGES[k][1] or row[k] == getattr(
        G.SIM_VERSIONS["v0"], k) for k in G.SIM_KNOBS)
    ok = {
        "pass_a1": row["a1"] >= 19,
        "pass_a2": row["a2_a"] <= A2_MAX["A"] * scale and row["a2_b"] <= A2_MAX["B"] * scale,
        "pass_b1": row["b1_straight"] <= 1 and row["b1_contact"] >= 18,
        "pass_r": row["r_a"] == 0 and row["r_b"] == 0,
        "pass_physical": physical,
    }
    return {**ok, "pass_all": all(ok.values())}


def select(rows: Sequence[dict[str, Any]]) -> tuple[dict[str, Any], bool]:
    """The selection rule: of the rows meeting every criterion, the fewest changed knobs, then
    the smallest relative change; with none, the lowest goal-steer count (A + B) among those
    meeting A1, B1, R and the physical reading (then the same tie-breaks). Returns the row and
    whether the fallback chose it."""
    def key(r: dict[str, Any]) -> tuple[float, ...]:
        return (r["n_changed"], r["relative_change"])

    full = [r for r in rows if r["pass_all"] and r["n_changed"] > 0]
    if full:
        return min(full, key=key), False
    rest = [r for r in rows if r["n_changed"] > 0 and r["pass_a1"] and r["pass_b1"]
            and r["pass_r"] and r["pass_physical"]]
    if not rest:
        raise RuntimeError("no screened candidate meets A1, B1, R and the physical reading")
    return min(rest, key=lambda r: (r["a2_a"] + r["a2_b"], *key(r))), True


def single_candidates() -> list[dict[str, float]]:
    """v0 itself, then each knob's candidates with the others at v0."""
    return [{}] + [{k: v} for k, vs in CANDIDATES.items() for v in vs]


def combinations(rows: Sequence[dict[str, Any]]) -> list[dict[str, float]]:
    """The combined stage from the single stage's rows: the knobs that move A2 (a candidate
    lowers goal-steer's A or B count by at least a third of v0's), every combination of v0's
    value and their candidates with at least two knobs changed (each knob cut to its two
    candidates of lowest A count when there are more than :data:`COMBINED_MAX`)."""
    by = {r["candidate"]: r for r in rows}
    base = by[json.dumps({})]
    movers: dict[str, list[float]] = {}
    for k, vs in CANDIDATES.items():
        mine = [by[json.dumps({k: v})] for v in vs if json.dumps({k: v}) in by]
        if any(base["a2_a"] - r["a2_a"] >= base["a2_a"] / 3 or
               base["a2_b"] - r["a2_b"] >= base["a2_b"] / 3 for r in mine):
            movers[k] = [r[k] for r in mine]

    def product(options: dict[str, list[float]]) -> list[dict[str, float]]:
        out = []
        for combo in itertools.product(*[[None, *vs] for vs in options.values()]):
            c = {k: v for k, v in zip(options, combo, strict=True) if v is not None}
            if len(c) >= 2:
                out.append(c)
        return out

    combos = product(movers)
    if len(combos) > COMBINED_MAX:
        best: dict[str, list[float]] = {}
        for knob, values in movers.items():
            ranked = sorted((by[json.dumps({knob: v})]["a2_a"], relative_change({knob: v}), v)
                            for v in values)
            best[knob] = [v for _, _, v in ranked[:2]]
        combos = product(best)
    return combos


def screen(candidates: Sequence[dict[str, float]], rows: list[dict[str, Any]],
           path: str | Path, workers: int = 1) -> list[dict[str, Any]]:
    """Measure the candidates not yet in ``rows`` (by knob values), writing the table after
    each; a bar counts episodes (one process) or candidates (``workers`` > 1)."""
    from tqdm import tqdm

    done = {r["candidate"] for r in rows}
    todo = [c for c in candidates if json.dumps(c, sort_keys=True) not in done]
    rows = list(rows)
    if not todo:
        return rows
    if workers == 1:
        with tqdm(total=len(todo) * episodes_per_candidate(), unit="episode",
                  desc="calibrate") as bar:
            for c in todo:
                rows.append(measure_candidate(c, progress=bar.update))
                write_rows(path, rows)
        return rows
    with ProcessPoolExecutor(workers) as pool, tqdm(total=len(todo), unit="candidate",
                                                    desc="calibrate") as bar:
        for future in as_completed([pool.submit(measure_candidate, c) for c in todo]):
            row = future.result()
            rows.append(row)
            write_rows(path, rows)
            bar.update(1)
    return rows


@dataclasses.dataclass(frozen=True)
class CalibrateConfig(Config):
    """``pegexplore calibrate``: screen the candidates, write the table and the figure."""

    stage: Literal["single", "all"] = "all"
    """``single``: one knob at a time only; ``all``: then the combinations of the knobs that
    move A2, and the selection."""
    workers: int = 1
    """Processes screening candidates in parallel (each candidate is one task)."""
    table: str = str(TABLE)
    """The table written (and resumed from)."""
    figure: str = str(FIGURE)
    """The figure's stem (``.png`` and ``.pdf``)."""

    def check(self) -> None:
        require(self.workers >= 1, "workers", "an integer >= 1", self.workers)
