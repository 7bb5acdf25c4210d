"""``pegexplore sweep FILE.toml --out DIR``: a grid of runs, resumable, in parallel.

A sweep file names a run kind, the fields shared by every run, a grid and the seeds::

    kind = "explore"            # or "ddpg", "bc", "sac"; default "explore"
    seeds = [0, 1, 2]
    [base]                      # fields of the kind's config (nested tables allowed)
    task = "A"
    episodes = 100
    [grid]                      # lists; every combination is run for every seed
    method = ["ours", "ucb-greedy"]
    "learner.kappa" = [1.0, 1.96]   # dotted keys (or nested tables) reach nested configs

It expands into ``len(product(grid)) * len(seeds)`` configs, all validated before anything
runs. Each run goes to its own directory ``DIR/<kind>-<hash>/``
(:mod:`pegexplore.rundir`); runs already complete are skipped, so a killed sweep
restarted with the same command finishes with the same results (an unfinished run is redone
from scratch). The remaining runs go to joblib's loky processes (default 2 workers, one torch
thread each) or to Ray (``--backend ray --address ADDR``; ``local`` starts a private local
instance): there each run executes in a scratch folder of its worker node and its finished
directory is landed in ``DIR`` by the driver, lost runs are retried
(:mod:`pegexplore.workbook.cluster`, docs/cluster.md). A run that raises is reported with
its config, the sweep goes on, and the command exits 1 at the end with the failures in
``DIR/sweep-<name>-failures.json``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Literal

from ..config import Config, require
from ..io import atomic_write_json
from ..rundir import is_complete, read_config, run_dir, run_hash
from .jobs import Job, run_one
from .sweep_spec import SweepSpec, expand, flatten_table, job_target

__all__ = ["SweepConfig", "SweepResult", "load_runs", "run_sweep", "run_sweeps"]

@dataclasses.dataclass(frozen=True)
class SweepConfig(Config):
    """How a sweep is executed (none of this changes a run's results)."""

    workers: int = 2
    """Parallel runs: joblib processes, or Ray CPUs requested for a ``local`` Ray instance."""
    backend: Literal["joblib", "ray"] = "joblib"
    """``joblib`` (loky processes on this machine) or ``ray`` (a Ray cluster, see address)."""
    address: str = "local"
    """Ray only: cluster address (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``) or ``local``
    for a private instance started and stopped by the sweep."""
    torch_threads: int = 1
    """torch threads in each run's process."""
    progress: bool = True
    """Show a tqdm bar over runs (with the time left) on stderr."""
    retries: int = 2
    """Ray only: times a run whose worker process or node died is resubmitted (then it is
    reported failed)."""
    patience: float = 120.0
    """Ray only: seconds the sweep waits while the cluster has no CPU left (every worker node
    lost) before it stops with an error, the finished runs kept."""

    def check(self) -> None:
        require(self.workers >= 1, "workers", "an integer >= 1", self.workers)
        require(self.retries >= 0, "retries", "an integer >= 0", self.retries)
        require(self.patience >= 0, "patience", "a number of seconds >= 0", self.patience)
        require(self.torch_threads >= 1, "torch_threads", "an integer >= 1", self.torch_threads)
        require(bool(self.address.strip()), "address", "a Ray address or 'local'", self.address)


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What a sweep did."""

    runs: list[Path]
    """Every run directory of the sweep, in expansion order."""
    skipped: int
    """Runs that were already complete."""
    failures: list[dict[str, Any]]
    """``{"path", "config", "error", "traceback"}`` per run that raised."""
    seconds: dict[str, float] = dataclasses.field(default_factory=dict)
    """Wall seconds of each run executed by this call, by run directory."""
    retried: int = 0
    """Resubmissions of runs whose Ray worker or node was lost (0 on joblib)."""


def _joblib_results(jobs: list[Job], workers: int) -> Iterator[dict[str, Any]]:
    if workers == 1:  # in this process: no start-up cost, easy to debug
        for job in jobs:
            yield run_one(*job)
        return
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=workers, backend="loky", return_as="generator_unordered",
                        pre_dispatch="n_jobs")
    yield from parallel(delayed(run_one)(*job) for job in jobs)


def run_sweep(spec: SweepSpec, root: str | Path, options: SweepConfig | None = None,
              log: Callable[[str], None] | None = None) -> SweepResult:
    """Run every incomplete config of ``spec`` into ``root`` (see the module docstring).

    Writes ``root/sweep-<name>.json`` (the kind and every run directory with its config)
    first and ``root/sweep-<name>-failures.json`` (possibly empty) last.
    """
    return run_sweeps([spec], root, options, log)[0]


def run_sweeps(specs: Sequence[SweepSpec], root: str | Path, options: SweepConfig | None = None,
               log: Callable[[str], None] | None = None,
               skip: Collection[str] = ()) -> list[SweepResult]:
    """:func:`run_sweep` for several sweeps through one pool of workers, so that no worker
    idles at the end of one sweep while another still has runs to do. A run shared by two
    sweeps runs once; each sweep gets its manifest, failures file and result, in order.
    Configs whose hash is in ``skip`` are not run (their results are known elsewhere, e.g.
    rows of a committed table); they are still listed in the manifest and ``runs``."""
    opts = options or SweepConfig()
    say = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    root = Path(root)
    expanded = [expand(spec) for spec in specs]  # every config validated before anything
    root.mkdir(parents=True, exist_ok=True)
    planned: list[tuple[SweepSpec, list[Path], int]] = []
    jobs: dict[str, Job] = {}  # run directory -> its job (a run shared by sweeps runs once)
    owner: dict[str, str] = {}  # run directory -> the first sweep that asked for it
    for spec, configs in zip(specs, expanded, strict=True):
        paths = [run_dir(root, spec.kind, c) for c in configs]
        for stale in root.glob(f".sweep-{spec.name}*.tmp"):  # left by a sweep killed mid-write
            stale.unlink(missing_ok=True)
        atomic_write_json(root / f"sweep-{spec.name}.json", {
            "kind": spec.kind, "base": spec.base, "grid": spec.grid, "seeds": spec.seeds,
            "runs": [{"path": p.name, "config": c.to_dict()}
                     for p, c in zip(paths, configs, strict=True)]})
        done = [is_complete(p) for p in paths]
        known = [not d and c.hash() in skip for c, d in zip(configs, done, strict=True)]
        todo = [(c, p) for c, p, d, k in zip(configs, paths, done, known, strict=True)
                if not (d or k)]
        reused = f", {sum(known)} known from tables" if any(known) else ""
        say(f"sweep {spec.name}: {len(configs)} runs, {sum(done)} already complete{reused}, "
            f"{len(todo)} to run ({opts.backend}, {opts.workers} worker(s))")
        target = job_target(spec.kind)
        for c, p in todo:
            jobs.setdefault(str(p), (spec.kind, target, c.to_dict(), str(root),
                                     opts.torch_threads))
            owner.setdefault(str(p), spec.name)
        planned.append((spec, paths, len(configs) - len(todo)))
    if opts.backend == "ray":
        from .cluster import ray_results
        from .transfer import clear_landing

        for key in jobs:
            clear_landing(root, Path(key).name)
        results = ray_results(jobs, opts.address, opts.workers, opts.torch_threads,
                              opts.retries, opts.patience)
    else:
        results = _joblib_results(list(jobs.values()), opts.workers)
    from tqdm import tqdm

    failed: dict[str, dict[str, Any]] = {}
    seconds: dict[str, float] = {}
    retried: dict[str, int] = {}
    desc = f"sweep {specs[0].name}" if len(specs) == 1 else f"{len(specs)} sweeps"
    with tqdm(total=len(jobs), desc=desc, unit="run", disable=not opts.progress or not jobs,
              file=sys.stderr) as bar:
        for res in results:
            seconds[res["path"]] = res["seconds"]
            retried[res["path"]] = res.get("attempts", 1) - 1
            if not res["ok"]:
                failed[res["path"]] = {k: res[k] for k in ("path", "config", "error",
                                                           "traceback")}
                bar.write(f"sweep {owner.get(res['path'], '?')}: run failed: {res['error']}\n"
                          "  config: "
                          f"{json.dumps(res['config'], sort_keys=True)}", file=sys.stderr)
            bar.update(1)
    out = []
    for spec, paths, skipped in planned:
        names = {str(p) for p in paths}
        failures = [f for path, f in failed.items() if path in names]
        atomic_write_json(root / f"sweep-{spec.name}-failures.json", failures)
        if failures:
            say(f"sweep {spec.name}: {len(failures)} run(s) failed; see "
                f"{root / f'sweep-{spec.name}-failures.json'}")
        done_here = {k: v for k, v in seconds.items() if k in names}
        again = sum(n for k, n in retried.items() if k in names)
        if opts.backend == "ray":
            say(f"sweep {spec.name}: {len(done_here) - len(failures)} run(s) landed in "
                f"{root}, {again} retried after a lost Ray worker or node")
        out.append(SweepResult(runs=paths, skipped=skipped, failures=failures,
                               seconds=done_here, retried=again))
    return out


def load_runs(root: str | Path, kind: str = "explore", complete_only: bool = True,
              sweep: str | None = None) -> Any:
    """A pandas DataFrame of the run directories under ``root``: one row per run, the
    flattened config (dotted names for nested fields) plus ``path`` and ``hash``.

    :param kind: the run kind (directory prefix).
    :param complete_only: leave out unfinished runs.
    :param sweep: only the runs listed by ``root/sweep-<sweep>.json``.
    """
    import pandas as pd

    root = Path(root)
    if sweep is not None:
        manifest = json.loads((root / f"sweep-{sweep}.json").read_text())
        dirs: Iterable[Path] = [root / r["path"] for r in manifest["runs"]]
    else:
        dirs = sorted(p for p in root.glob(f"{kind}-*") if p.is_dir())
    rows = []
    for d in dirs:
        if not (d / "config.json").is_file() or (complete_only and not is_complete(d)):
            continue
        row = flatten_table(read_config(d))
        row.update(path=str(d), hash=run_hash(d), complete=is_complete(d))
        rows.append(row)
    return pd.DataFrame(rows)
