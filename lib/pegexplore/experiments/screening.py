"""The pre-registered screening study: which learner configuration of each method
keeps a working uncertainty signal (Sec. IV), and the best of those by the paper's rule.

Protocol and selection rule are in ``docs/learner-health.md`` ("The screening study
(pre-registered)"); the scale is the profile's ``[screening]`` section. Every run writes its
health probes (:mod:`pegexplore.exploration.health`); the per-run table
``data/screening_runs.csv`` holds their medians over the rows after the random episodes
(``health_*`` columns).

Selection (:func:`select_configs`): a configuration is *healthy* when the median over its
seeds of the per-run medians has ``dead_heads <= 1``, ``ucb_range >= 0.1`` and
``novelty_ratio > 1`` (a missing or NaN median is not healthy); each method's selection is
the healthy configuration with the best mean number of successful episodes (Sec. V-A's rule),
ties to the literal configuration, then to fewer fields changed from it, then grid order; when
none is healthy the literal configuration is kept, labelled "no healthy configuration".

On the calibrated v1 tasks (``version="v1"``; ``docs/learner-health.md``, "Screening on v1"):
the same grid, seeds, episodes and base with ``env_version="v1"`` and the profile's
``v1_base``, into ``data/screening_v1_runs.csv``; its selection goes to
``lib/pegexplore/selected_v1.toml`` (:func:`screening_stem` names every file of a version).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Set
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..config import Config, ConfigError, require
from ..errors import UserError
from ..workbook.profiles import PROFILE_NAMES, load_profile
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec, expand, flatten_table
from .common import exploration_spec, summarise_runs

__all__ = [
    "DEAD_HEADS_MAX",
    "NOVELTY_RATIO_MIN",
    "SCREENING_VERSIONS",
    "UCB_RANGE_MIN",
    "run_screening",
    "screening_specs",
    "screening_stem",
    "screening_table",
    "select_configs",
    "selection_entries",
    "write_selection",
]

DEAD_HEADS_MAX = 1
"""Healthy: median dead heads at most this."""
UCB_RANGE_MIN = 0.1
"""Healthy: median ``ucb_range`` at least this (a tenth of one step's reward range [-1, 0])."""
NOVELTY_RATIO_MIN = 1.0
"""Healthy: median ``novelty_ratio`` above this (more uncertain far from the data)."""
NO_HEALTHY = "no healthy configuration"
"""The selection label of a method none of whose configurations is healthy."""


SCREENING_VERSIONS = ("v0", "v1")
"""The simulator versions the screening runs on (``ExplorationConfig.env_version``)."""


def screening_stem(version: str = "v0") -> str:
    """The stem of ``version``'s screening files in the profile's data folder:
    ``screening`` (v0: ``screening_runs.csv``, ``screening_selection.csv``, ``screening.md``)
    or ``screening_v1`` (``screening_v1_runs.csv``, ...). An unknown version: a
    :class:`~pegexplore.errors.UserError`."""
    if version not in SCREENING_VERSIONS:
        raise UserError(f"env version {version!r} is invalid: must be one of "
                        f"{', '.join(SCREENING_VERSIONS)}")
    return "screening" if version == "v0" else f"screening_{version}"


def screening_specs(wb: Workbook, version: str = "v0") -> list[SweepSpec]:
    """One sweep per method of the profile's ``[screening]`` grid: its seeds, its episodes,
    the profile's shared fields, then the screening's ``base``. ``version="v1"``: the same
    sweeps on the calibrated tasks (``screenv1-<task>-<method>``; ``env_version="v1"`` and
    the profile's ``v1_base`` under the screening's ``base``, which stays the protocol)."""
    stem = screening_stem(version)
    sc = wb.profile.screening
    if not sc:
        raise UserError(f"profile {wb.profile.name!r} has no [screening] section")
    prefix, extra = ("screen", {}) if stem == "screening" else (
        f"screen{version}", {"env_version": version, **wb.profile.v1_base})
    return [exploration_spec(wb, f"{prefix}-{sc['task']}-{method}",
                             {**extra, "task": sc["task"], "method": method,
                              "episodes": sc["episodes"], **sc.get("base", {})},
                             grid=grid, seeds=sc["seeds"])
            for method, grid in sc["grid"].items()]


def changes_from_literal(specs: list[SweepSpec]) -> dict[str, int]:
    """config hash -> number of grid fields whose value differs from the literal one (the
    value of the spec's base, i.e. the config the figures run: the paper's equations)."""
    out: dict[str, int] = {}
    for spec in specs:
        literal = flatten_table(expand(dataclasses.replace(spec, grid={}))[0].to_dict())
        for cfg in expand(spec):
            flat = flatten_table(cfg.to_dict())
            out[cfg.hash()] = sum(flat[k] != literal[k] for k in spec.grid)
    return out


def summarise_screening(specs: list[SweepSpec]) -> Callable[[list[Path]], pd.DataFrame]:
    """The summary function of the screening's runs: the compact table's row of each run
    (health summary included) plus ``changes`` (fields changed from the literal
    configuration)."""
    summarise = summarise_runs(specs)
    changes = changes_from_literal(specs)

    def summarise_with_changes(paths: list[Path]) -> pd.DataFrame:
        df = summarise(paths)
        return df.assign(changes=[changes[h] for h in df["hash"]]) if len(df) else df

    return summarise_with_changes


def run_screening(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """The screening's runs (cached, resumable) summarised into ``data/screening_runs.csv``
    (``version="v1"``: ``data/screening_v1_runs.csv``), one row per run
    (:func:`summarise_screening`)."""
    specs = screening_specs(wb, version)
    return wb.table(f"{screening_stem(version)}_runs", specs, summarise_screening(specs))


def _median(x: pd.Series) -> float:
    v = x.to_numpy(np.float64)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else float("nan")


def screening_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per configuration (task, method, point): seeds, mean and s.e. of the successful
    episodes, the medians over seeds of the per-run health medians (``dead_heads``,
    ``ucb_range``, ``novelty_ratio``; NaN for tables without health columns), ``changes`` and
    ``healthy``."""
    runs = runs.copy()
    for m in ("dead_heads", "ucb_range", "novelty_ratio"):
        if f"health_{m}" not in runs:
            runs[f"health_{m}"] = np.nan
    if "changes" not in runs:
        runs["changes"] = [len(json.loads(p)) if p else 0 for p in runs["point"]]
    g = (runs.groupby(["task", "method", "point"], sort=False)
         .agg(seeds=("seed", "nunique"), mean_successes=("successes", "mean"),
              sem=("successes", "sem"), dead_heads=("health_dead_heads", _median),
              ucb_range=("health_ucb_range", _median),
              novelty_ratio=("health_novelty_ratio", _median), changes=("changes", "min"))
         .reset_index())
    g["healthy"] = ((g["dead_heads"] <= DEAD_HEADS_MAX) & (g["ucb_range"] >= UCB_RANGE_MIN)
                    & (g["novelty_ratio"] > NOVELTY_RATIO_MIN))
    return g


def select_configs(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (task, method), the selected configuration (module docstring): a row of
    :func:`screening_table` plus ``selection``: ``healthy`` or "no healthy configuration"."""
    table = screening_table(runs)
    table["order"] = range(len(table))
    out = []
    for _, g in table.groupby(["task", "method"], sort=False):
        healthy = g[g["healthy"]]
        if len(healthy):
            best = healthy.sort_values(["mean_successes", "changes", "order"],
                                       ascending=[False, True, True]).iloc[0]
            label = "healthy"
        else:
            best = g.sort_values(["changes", "order"]).iloc[0]
            label = NO_HEALTHY
        out.append({**best.drop("order").to_dict(), "selection": label})
    return pd.DataFrame(out)


def selection_entries(selection: pd.DataFrame, base: dict[str, Any],
                      keep_grid: Set[str] = frozenset()) -> dict[str, dict[str, Any]]:
    """Per method, the entry of the selection file (:mod:`pegexplore.learner.presets`): its label,
    task, mean successes, health medians and ``overrides`` (learner field -> value): the
    selected point's fields plus the screening base's learner fields (e.g. ``update_impl =
    "fused"``, the path the screening ran on) except those in ``keep_grid`` (the figures'
    grid, e.g. ``learner.lr``, stays searched). No overrides when the selection is the
    literal configuration or no configuration is healthy."""
    out: dict[str, dict[str, Any]] = {}
    for _, row in selection.iterrows():
        point = json.loads(row["point"]) if row["point"] else {}
        overrides: dict[str, Any] = {}
        if row["selection"] == "healthy" and int(row["changes"]) > 0:
            fields = {**{k: v for k, v in base.items() if k not in keep_grid}, **point}
            bad = sorted(k for k in fields if not k.startswith("learner."))
            if bad:
                raise ValueError(f"selected point of {row['method']} sets non-learner "
                                 f"field(s) {', '.join(bad)}")
            overrides = {k.removeprefix("learner."): v for k, v in sorted(fields.items())}
        out[str(row["method"])] = {
            "selection": str(row["selection"]), "task": str(row["task"]),
            "point": str(row["point"]), "seeds": int(row["seeds"]),
            "mean_successes": float(row["mean_successes"]),
            "dead_heads": float(row["dead_heads"]), "ucb_range": float(row["ucb_range"]),
            "novelty_ratio": float(row["novelty_ratio"]), "overrides": overrides}
    return out


def write_selection(wb: Workbook, runs: pd.DataFrame, version: str = "v0",
                    path: Path | None = None) -> Path:
    """Write the screening's selection (:func:`select_configs` of the complete table
    ``runs``) as the selected learner presets: for the default profile into the library's
    :data:`pegexplore.learner.presets.SELECTION_FILE` (then ``learner_preset="selected"``, the
    default, runs it), for other profiles into ``<data>/screening_selected.toml`` unless
    ``path`` is given. ``version="v1"``: the screening on v1's, into
    :data:`~pegexplore.learner.presets.SELECTION_V1_FILE` (other profiles:
    ``<data>/screening_v1_selected.toml``). Provenance: the table's path and SHA-256, profile,
    runs, commit (and, on v1, the env version)."""
    import hashlib

    from ..learner.presets import SELECTION_FILE, SELECTION_V1_FILE, write_selection_file
    from ..paths import ROOT
    from ..rundir import git_commit

    stem = screening_stem(version)
    sc = wb.profile.screening
    base = {k: v for k, v in sc.get("base", {}).items() if k.startswith("learner.")}
    keep = {k for g in wb.profile.grid.values() for k in g}
    entries = selection_entries(select_configs(runs), base, keep)
    table = wb.paths.data / f"{stem}_runs.csv"
    if path is None:
        library = SELECTION_FILE if version == "v0" else SELECTION_V1_FILE
        path = library if wb.profile.name == "default" else wb.paths.data / f"{stem}_selected.toml"
    provenance = {
        "table": str(table.relative_to(ROOT)) if table.is_relative_to(ROOT) else str(table),
        "table_sha256": hashlib.sha256(table.read_bytes()).hexdigest() if table.is_file()
        else "", "profile": wb.profile.name, "runs": len(runs), "commit": git_commit(),
        "rule": "README, Learner health and the screening study (pre-registered)",
        **({} if version == "v0" else {"env_version": version})}
    on = "" if version == "v0" else f" on the {version} tasks (env_version=\"{version}\")"
    header = (f"# The selected learner settings of each method{on}, written by\n"
              "# pegexplore.experiments.screening.write_selection (`pegexplore screen`) from the\n"
              "# table in [provenance]; do not edit by hand. learner_preset=\"selected\" (the\n"
              "# default) applies a method's overrides to the learner fields left at their\n"
              "# defaults.\n")
    return write_selection_file(provenance, entries, path, header=header)


# ---- the command line ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ScreenConfig(Config):
    """How ``pegexplore screen`` runs the screening study."""

    profile: str = "default"
    """Experiment scale: its ``[screening]`` section (smoke, quick or default)."""
    workers: int = 2
    """Parallel runs (processes)."""

    def check(self) -> None:
        require(self.profile in PROFILE_NAMES, "profile", "one of " + ", ".join(PROFILE_NAMES),
                self.profile)
        require(self.workers >= 1, "workers", "an integer >= 1", self.workers)
        if not load_profile(self.profile).screening:
            raise ConfigError(f"profile {self.profile!r} has no [screening] section")
