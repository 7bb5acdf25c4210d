"""``pegexplore verify``: rerun a fixed sample of a profile's committed exploration runs on this
machine and say, per run, whether its numbers are identical to the committed row and, if not,
whether they are consistent with the committed configuration's seeds (docs/reproducibility.md).

The sample (:func:`sample`): the exploration tables that are here, in the order Fig. 3,
Fig. 4, the design ablations C9/C10, the robot's abort sensitivity, then the same on the v1
tasks (:data:`FIGURES`; Fig. 5's
DDPG runs are not sampled: they need the demonstration runs, and hours), and in each
the first row, in table order, of every method and learner preset (a row already sampled
from an earlier table, the same config hash, is passed over). ``--runs N`` keeps the first N
of that list.

- **identical**: every result column of the rerun's row (all but the measured times
  :data:`TIME_COLUMNS`) equals the committed cell as written in the CSV;
- **consistent**: the rerun's successful episodes lie within [min, max] of the committed rows
  of the same configuration (same sweep and grid point, every seed; :func:`seed_range`).

The reruns go through the sweep machinery into ``build/<profile>/verify/runs`` (emptied
first), never into the run cache, and the summary functions of the tables make their rows.
The command prints the core-seconds it will take (from the committed rows' ``wall_s``) before
any run, one line per run, and exits 1 when a rerun falls outside its configuration's range.
"""

from __future__ import annotations

import dataclasses
import io
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pandas as pd

from ..config import Config, require
from ..errors import UserError
from ..workbook.profiles import PROFILE_NAMES
from ..workbook.session import Workbook
from ..workbook.sweep import run_sweeps
from ..workbook.sweep_spec import SweepSpec, expand
from .common import summarise_runs
from .fig3 import (
    V0_SELECTION_TABLE,
    design_specs,
    fig3_specs,
    summarise_v0_selection,
    v0_selection_specs,
)
from .fig4 import fig4_specs
from .robot import robot_abort_specs, summarise_robot_abort

__all__ = ["TIME_COLUMNS", "Sampled", "VerifyConfig", "compare", "sample",
           "seed_range", "verify"]

FIGURES = {"fig3_runs": "Fig. 3", "fig4_runs": "Fig. 4", "fig3_design": "C9/C10",
           "robot_abort_runs": "robot (C11)", "fig3_v1_runs": "Fig. 3 v1",
           "fig4_v1_runs": "Fig. 4 v1", "fig3_design_v1": "C9/C10 v1",
           "robot_abort_runs_v1": "robot (C11) v1",
           V0_SELECTION_TABLE: "Fig. 3 v1 (the v0 selection)"}
"""The tables verify samples from (their exploration runs), with the figure each draws."""
TIME_COLUMNS = frozenset({"wall_s", "sim_s", "update_s", "plan_s", "act_s", "health_s"})
"""Measured times: they differ on every run and are not compared."""
Summarise = Callable[[list[Path]], pd.DataFrame]
"""A table's summary function: run directories -> its rows."""
LABEL_COLUMNS = frozenset({"sweep", "point", "learner_preset", "condition"})
"""Labels given by the specs, not computed by the run."""


@dataclasses.dataclass(frozen=True)
class Sampled:
    """One committed run chosen for a rerun."""

    table: str
    """The committed table it is a row of."""
    spec: SweepSpec
    """The profile's sweep it belongs to."""
    config: Config
    """Its config (the committed row's config hash)."""
    row: pd.Series
    """The committed row, every cell as the text in the CSV."""
    summarise: Summarise
    """The table's summary function (run directories -> rows)."""

    @property
    def label(self) -> str:
        r = self.row
        preset = f"/{r['learner_preset']}" if r.get("learner_preset") else ""
        return (f"{FIGURES[self.table]} {r['method']}{preset} task {r['task']} seed {r['seed']} "
                f"{r['hash']}")


def _committed(path: Path) -> pd.DataFrame:
    """A committed table with every cell as its text (what "identical" compares)."""
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def _tables(wb: Workbook) -> Iterator[tuple[str, list[SweepSpec], Summarise]]:
    """(table, its specs, its summary function) of the tables of :data:`FIGURES` that are
    here, in that order (the later ones' specs are built from Fig. 3's table)."""
    data = wb.paths.data
    if not (data / "fig3_runs.csv").is_file():
        return
    fig3 = wb.fig3_runs()
    build: dict[str, tuple[Callable[[], list[SweepSpec]], Callable[..., Summarise]]] = {
        "fig3_runs": (lambda: fig3_specs(wb), summarise_runs),
        "fig4_runs": (lambda: fig4_specs(wb, fig3), summarise_runs),
        "fig3_design": (lambda: design_specs(wb, fig3), summarise_runs),
        "robot_abort_runs": (lambda: robot_abort_specs(wb), summarise_robot_abort),
    }
    if (data / "fig3_v1_runs.csv").is_file():  # the v1 tables after the v0 ones
        fig3_v1 = wb.read_table("fig3_v1_runs")
        build |= {
            "fig3_v1_runs": (lambda: fig3_specs(wb, "v1"), summarise_runs),
            V0_SELECTION_TABLE: (lambda: v0_selection_specs(wb), summarise_v0_selection),
            "fig4_v1_runs": (lambda: fig4_specs(wb, fig3_v1, "v1"), summarise_runs),
            "fig3_design_v1": (lambda: design_specs(wb, fig3_v1, "v1"), summarise_runs),
            "robot_abort_runs_v1": (lambda: robot_abort_specs(wb, "v1"),
                                    lambda specs: summarise_robot_abort(specs, "v1")),
        }
    for name, (specs_of, summary_of) in build.items():
        if (data / f"{name}.csv").is_file():
            specs = specs_of()
            yield name, specs, summary_of(specs)


def sample(wb: Workbook, runs: int | None = None) -> list[Sampled]:
    """The runs verify reruns for ``wb``'s profile, in the module docstring's fixed order;
    the first ``runs`` of them when given."""
    out: list[Sampled] = []
    seen: set[str] = set()
    for name, specs, summarise in _tables(wb):
        path = wb.paths.data / f"{name}.csv"
        wb.read_table(name)  # validated: a damaged table stops here, naming its line
        table = _committed(path)
        configs = {c.hash(): (s, c) for s in specs if s.kind == "explore" for c in expand(s)}
        methods: set[tuple[str, str]] = set()
        for _, row in table.iterrows():
            h, key = row["hash"], (row["method"], row.get("learner_preset", ""))
            if key in methods or h in seen or h not in configs:
                continue
            methods.add(key)
            seen.add(h)
            spec, cfg = configs[h]
            out.append(Sampled(name, spec, cfg, row, summarise))
    return out if runs is None else out[:runs]


def seed_range(wb: Workbook, s: Sampled) -> tuple[int, int, int]:
    """(min, max, number of seeds) of the successful episodes of the committed rows of
    ``s``'s configuration: its table's rows of the same sweep and grid point."""
    table = _committed(wb.paths.data / f"{s.table}.csv")
    same = table[(table["sweep"] == s.row["sweep"]) & (table["point"] == s.row["point"])]
    values = same["successes"].astype(int)
    return int(values.min()), int(values.max()), len(values)


def compare(committed: pd.Series, rerun: pd.DataFrame) -> list[str]:
    """The result columns (all but :data:`TIME_COLUMNS` and the labels) whose rerun cell,
    written as the tables write it, differs from the committed text (empty: identical)."""
    text = rerun.to_csv(index=False, lineterminator="\n")
    row = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False).iloc[0]
    keys = [k for k in committed.index if k in row.index
            and k not in TIME_COLUMNS | LABEL_COLUMNS]
    return [k for k in keys if committed[k] != row[k]]


def _one_run_spec(s: Sampled) -> SweepSpec:
    """A sweep of exactly ``s``'s config (its name kept, for the estimate's fallback)."""
    base = s.config.to_dict()
    seed = base.pop("seed")
    spec = SweepSpec(name=s.spec.name, kind=s.spec.kind, base=base, grid={}, seeds=[seed])
    (again,) = expand(spec)
    if again.hash() != s.config.hash():  # the config must round-trip through its dict
        raise RuntimeError(f"{s.label}: its config does not rebuild to the same hash")
    return spec


def verify(wb: Workbook, runs: int | None = None, out: Any = None) -> int:
    """Rerun :func:`sample` and print the verdicts on ``out`` (default stdout); the exit
    status: 0 when every rerun is identical or consistent, 1 when one falls outside."""
    out = out or sys.stdout
    chosen = sample(wb, runs)
    if not chosen:
        raise UserError(f"profile {wb.profile.name} has no committed exploration table in "
                        f"{wb.paths.data} to verify (run `make figures PROFILE="
                        f"{wb.profile.name}` first)")
    specs = [_one_run_spec(s) for s in chosen]
    todo = {s.config.hash(): (spec.name, s.config) for s, spec in zip(chosen, specs,
                                                                        strict=True)}
    print(f"verify {wb.estimate(todo)}", file=out, flush=True)
    scratch = wb.paths.build / "verify" / "runs"
    shutil.rmtree(scratch, ignore_errors=True)
    results = run_sweeps(specs, scratch, wb.sweep_options())
    outside = 0
    for s, res in zip(chosen, results, strict=True):
        if res.failures:
            raise RuntimeError(f"{s.label}: the rerun failed: {res.failures[0]['error']}")
        fresh = s.summarise(list(res.runs))
        diff = compare(s.row, fresh)
        if not diff:
            print(f"{s.label}: identical", file=out)
            continue
        got, lo, hi, n = int(fresh["successes"].iloc[0]), *seed_range(wb, s)
        ok = lo <= got <= hi
        outside += not ok
        print(f"{s.label}: differs in {', '.join(diff[:4])}{' ...' if len(diff) > 4 else ''}"
              f" ({got} successful episodes, committed {s.row['successes']}): "
              f"{'consistent with' if ok else 'OUTSIDE'} the committed range [{lo}, {hi}] of "
              f"{n} seed(s)", file=out)
    print(f"verify {wb.profile.name}: {len(chosen)} run(s), "
          f"{outside} outside their configuration's seed range", file=out)
    return 1 if outside else 0


@dataclasses.dataclass(frozen=True)
class VerifyConfig(Config):
    """What ``pegexplore verify`` reruns."""

    profile: str = "default"
    """The profile whose committed tables are checked: smoke, quick, default or paper."""
    workers: int = 1
    """Reruns side by side (processes; one torch thread each)."""

    def check(self) -> None:
        require(self.profile in PROFILE_NAMES, "profile", "one of " + ", ".join(PROFILE_NAMES),
                self.profile)
        require(self.workers >= 1, "workers", "an integer >= 1", self.workers)
