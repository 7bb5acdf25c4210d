"""A sweep file parsed and expanded: the run kinds, :class:`SweepSpec`, and every config of its
grid times its seeds, validated (the file's format: :mod:`pegexplore.workbook.sweep`)."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..config import Config, ConfigError, from_mapping, load_toml, merge, require, set_dotted
from ..ddpg.bc import BCConfig, run_bc_in
from ..ddpg.sac import SACConfig, run_sac_in
from ..ddpg.train import DDPGConfig
from ..ddpg.train import run_in as run_ddpg_in
from ..exploration.runner import ExplorationConfig
from ..exploration.runner import run_in as run_exploration_in

__all__ = ["RUN_KINDS", "SweepSpec", "config_class", "expand", "flatten_table", "job_target",
           "load_sweep", "parse_sweep"]

RunIn = Callable[[str | Path, Any], Path]
"""``run_in(root, cfg) -> Path``: run ``cfg`` into ``root/<kind>-<config hash>/``."""

RUN_KINDS: dict[str, tuple[type[Config], RunIn]] = {
    "explore": (ExplorationConfig, run_exploration_in),
    "ddpg": (DDPGConfig, run_ddpg_in),
    "bc": (BCConfig, run_bc_in),
    "sac": (SACConfig, run_sac_in),
}
"""Run kind -> (config class, ``run_in(root, cfg) -> Path``).

A kind's ``run_in`` writes ``root/<kind>-<config hash>/`` with :mod:`pegexplore.rundir` and
returns at once when that run is already complete. A sweep's jobs carry a kind by name
(:func:`job_target`), so that its joblib or Ray worker imports it there; the config class must
be reachable by its name in ``run_in``'s module."""

_SWEEP_KEYS = {"kind", "base", "grid", "seeds"}


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file."""

    name: str
    """The sweep's name (the file's stem); names its manifest and failures files."""
    kind: str
    """Run kind, a key of :data:`RUN_KINDS`."""
    base: dict[str, Any]
    """Fields shared by every run (nested tables for nested configs)."""
    grid: dict[str, list[Any]]
    """Dotted field name -> values, in file order."""
    seeds: list[int]
    """Seeds, each run for every grid point."""


def flatten_table(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": [1]}}`` -> ``{"a.b": [1]}`` (non-table values are leaves)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, Mapping):
            out.update(flatten_table(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (unknown keys, empty lists, a seed in the grid...)."""
    p = Path(path)
    data = load_toml(p)
    return parse_sweep(data, name=p.stem)


def parse_sweep(data: Mapping[str, Any], name: str = "sweep") -> SweepSpec:
    """Check a sweep table (see the module docstring) into a :class:`SweepSpec`."""
    unknown = sorted(set(data) - _SWEEP_KEYS)
    if unknown:
        raise ConfigError(f"sweep {name}: unknown key(s) {', '.join(unknown)}; "
                          f"valid keys: {', '.join(sorted(_SWEEP_KEYS))}")
    kind = data.get("kind", "explore")
    require(kind in RUN_KINDS, "kind", "one of " + ", ".join(map(repr, RUN_KINDS)), kind)
    base = data.get("base", {})
    require(isinstance(base, Mapping), "base", "a table of config fields", base)
    grid = flatten_table(data.get("grid", {}))
    for k, v in grid.items():
        require(isinstance(v, list) and len(v) > 0, f"grid.{k}", "a non-empty list", v)
    seeds = data.get("seeds", [0])
    require(isinstance(seeds, list) and len(seeds) > 0
            and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds),
            "seeds", "a non-empty list of non-negative integers", seeds)
    require(len(set(seeds)) == len(seeds), "seeds", "a list without repeats", seeds)
    for where, keys in (("base", flatten_table(base)), ("grid", grid)):
        require("seed" not in keys, f"{where}.seed", "absent: list seeds in `seeds = [...]`",
                keys.get("seed"))
    return SweepSpec(name=name, kind=kind, base=dict(base), grid=grid, seeds=list(seeds))


def config_class(kind: str) -> type[Config]:
    """The config class of a run kind."""
    return RUN_KINDS[kind][0]


def job_target(kind: str) -> tuple[str, str, str]:
    """``(module, config class, run function)`` of a run kind, by name, for a sweep's job
    (:data:`pegexplore.workbook.jobs.Job`)."""
    cls, run_in = RUN_KINDS[kind]
    return run_in.__module__, cls.__name__, run_in.__name__


def expand(spec: SweepSpec) -> list[Config]:
    """Every config of the sweep: the grid's product (file order) times the seeds, validated.

    A config listed twice (the same hash) is kept once.
    """
    cls = config_class(spec.kind)
    keys = list(spec.grid)
    out: dict[str, Config] = {}
    for values in itertools.product(*(spec.grid[k] for k in keys)):
        point: dict[str, Any] = {}
        for k, v in zip(keys, values, strict=True):
            set_dotted(point, k, v)
        for seed in spec.seeds:
            cfg = from_mapping(cls, merge(merge(spec.base, point), {"seed": seed}))
            out.setdefault(cfg.hash(), cfg)
    return list(out.values())
