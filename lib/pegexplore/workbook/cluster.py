"""Sweeps on a Ray cluster: code shipped, versions checked, results landed, lost runs retried.

``pegexplore sweep --backend ray --address ADDR`` (:mod:`pegexplore.workbook.sweep`) connects to the
cluster with this package as a Ray ``runtime_env`` ``py_modules`` entry (the driver's own
copy, so workers need only the pinned dependencies, not the code), then, before any run:

- checks each worker node with CPUs: torch, numpy, pymunk and gymnasium must have the
  driver's versions and the package the driver's source (:func:`installed_versions`); a
  difference is a one-line error naming the package and both versions. Each run checks
  again (for nodes that join later);
- runs each config in a scratch folder of its worker (:func:`run_on_worker`); the finished run
  directory comes back as bytes and is landed atomically in the driver's root
  (:mod:`pegexplore.workbook.transfer`), so no run lives only on a worker's disk;
- resubmits a run whose worker process or node died (:func:`drive`; runs are idempotent
  by config hash, a landed run is never written twice) up to ``retries`` times, counted in
  each result's ``attempts``; a cluster without CPUs, at the start or for ``patience``
  seconds later (every worker node lost), ends the sweep with a one-line error, the runs
  landed so far kept.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import socket
import sys
import tempfile
import time
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from ..errors import UserError
from ..rundir import git_commit
from .jobs import Job, run_one
from .transfer import RUN_INPUTS, land_run, pack_inputs, pack_run, restore_inputs, unpack_inputs

__all__ = ["PINNED", "Backend", "Lost", "connect_ray", "drive", "installed_versions",
           "ray_results", "run_on_worker", "runtime_env", "version_mismatch"]

PINNED = ("torch", "numpy", "pymunk", "gymnasium")
"""Distributions whose versions every worker node must share with the driver (a run's
numbers depend on them); the rest of environment.txt does not enter a run."""

PACKAGE = Path(__file__).resolve().parents[1]
"""The package folder the driver imports, shipped to the cluster as it is."""


def source_digest(package: Path = PACKAGE) -> str:
    """A short hash of the package's source (``*.py`` and ``*.toml``, paths and bytes)."""
    h = hashlib.sha256()
    for f in sorted(p for p in package.rglob("*") if p.suffix in (".py", ".toml")):
        h.update(f.relative_to(package).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:12]


def installed_versions() -> dict[str, str]:
    """Versions of the :data:`PINNED` distributions here (``missing`` when absent) and the
    source digest of the ``pegexplore`` package this process imports."""
    out = {}
    for name in PINNED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "missing"
    out["pegexplore"] = "source " + _own_digest()
    return out


@functools.cache
def _own_digest() -> str:  # a process's package does not change while it runs
    return source_digest(PACKAGE)


def version_mismatch(expected: Mapping[str, str], got: Mapping[str, str],
                     where: str) -> str | None:
    """One line naming each package whose version in ``got`` differs from ``expected``'s
    (the driver's), or None when they agree."""
    diffs = [f"{k} {got.get(k, 'missing')}, the driver has {v}"
             for k, v in expected.items() if got.get(k, "missing") != v]
    if not diffs:
        return None
    return (f"{where}: {'; '.join(diffs)} (every node needs the pinned environment.txt; "
            "see docs/cluster.md)")


def run_on_worker(kind: str, target: tuple[str, str, str], cfg: dict[str, Any],
                  torch_threads: int, expected: Mapping[str, str],
                  inputs: Mapping[str, dict[str, bytes]]) -> dict[str, Any]:
    """One run on a worker: check versions, run ``cfg`` in a scratch folder (its input runs
    landed beside it), return :func:`pegexplore.workbook.jobs.run_one`'s report with the finished
    run directory packed as ``files`` (or ``fatal``, the one-line version mismatch)."""
    bad = version_mismatch(expected, installed_versions(), f"worker node {socket.gethostname()}")
    if bad:
        return {"ok": False, "fatal": bad}
    with tempfile.TemporaryDirectory(prefix="pegexplore-run-") as scratch:
        local = unpack_inputs(kind, cfg, inputs, Path(scratch) / "inputs")
        res = run_one(kind, target, local, str(Path(scratch) / "runs"), torch_threads)
        if res["ok"]:
            res["files"] = pack_run(res["path"])
        return res


class Lost(Exception):
    """A run's result never came back: its worker process or node died (a system failure,
    not an error of the run)."""


class Backend(Protocol):
    """Where :func:`drive` sends runs (Ray, or a fake in the tests)."""

    def submit(self, key: str) -> Hashable:
        """Start the run ``key``; a handle to wait on."""

    def wait(self, handles: Sequence[Hashable], timeout: float) -> list[Hashable]:
        """Those of ``handles`` that finished (at least one, or none after ``timeout`` s)."""

    def result(self, key: str, handle: Hashable) -> dict[str, Any]:
        """The finished run's report (landed); raises :class:`Lost` or a fatal UserError."""

    def cpus(self) -> float:
        """CPUs of the cluster's live nodes."""

    def cancel(self, handles: Sequence[Hashable]) -> None:
        """Give up the runs of ``handles``."""


def drive(keys: Sequence[str], backend: Backend, retries: int, patience: float,
          poll: float = 1.0, clock: Callable[[], float] = time.monotonic
          ) -> Iterator[tuple[str, dict[str, Any]]]:
    """Run every key through ``backend``, yielding ``(key, report)`` as each finishes, each
    key exactly once; ``report["attempts"]`` counts its submissions. A lost run is
    resubmitted up to ``retries`` times, then reported failed; ``patience`` seconds without
    a CPU in the cluster raise a UserError (the runs not done are cancelled)."""
    handles = {backend.submit(k): k for k in keys}
    attempts = dict.fromkeys(keys, 1)
    starved: float | None = None
    try:
        while handles:
            ready = backend.wait(list(handles), poll)
            for h in ready:
                key = handles.pop(h)
                try:
                    res = backend.result(key, h)
                except Lost as e:
                    if attempts[key] > retries:
                        yield key, {"ok": False, "attempts": attempts[key], "seconds": 0.0,
                                    "error": f"lost {attempts[key]} time(s) with its Ray "
                                             f"worker or node (retries={retries}): {e}",
                                    "traceback": ""}
                    else:
                        attempts[key] += 1
                        handles[backend.submit(key)] = key
                    continue
                yield key, {**res, "attempts": attempts[key]}
            if ready or backend.cpus() > 0:
                starved = None
            elif starved is None:
                starved = clock()
            elif clock() - starved >= patience:
                raise UserError(f"the Ray cluster has had no CPUs for {patience:g} s (its "
                                f"worker nodes were lost): {len(handles)} run(s) not done, "
                                "the finished ones are kept; rerun the same command once "
                                "it has workers again")
    finally:
        if handles:
            backend.cancel(list(handles))


AUTH_HINT = ("it requires Ray's token authentication: set RAY_AUTH_MODE=token and give the "
             "cluster's token (~/.ray/auth_token, RAY_AUTH_TOKEN_PATH or RAY_AUTH_TOKEN; "
             "see docs/cluster.md)")


def _refused(e: BaseException) -> bool:
    """Whether a failed ``ray.init`` was refused for a missing or wrong auth token."""
    text = f"{type(e).__name__} {e}"
    return "AuthenticationError" in text or "InvalidAuthToken" in text


def _line(e: BaseException, last: bool = False) -> str:
    lines = [s.strip() for s in str(e).splitlines() if s.strip()] or [type(e).__name__]
    return lines[-1] if last else lines[0]


class RayBackend:
    """:class:`Backend` on a connected Ray cluster: one CPU per run, no Ray retries (lost
    runs are resubmitted by :func:`drive`), results landed in the driver's root."""

    def __init__(self, ray: Any, jobs: Mapping[str, Job], expected: Mapping[str, str]):
        self.ray, self.jobs, self.expected = ray, jobs, dict(expected)
        self.task = ray.remote(num_cpus=1, max_retries=0)(run_on_worker)
        self.inputs: dict[tuple[str, ...], Any] = {}  # input run dirs -> packed, in Ray

    def submit(self, key: str) -> Hashable:
        kind, target, cfg, _, threads = self.jobs[key]
        dirs = (kind, *cfg.get(RUN_INPUTS.get(kind, ""), []))
        if dirs not in self.inputs:  # each input run is put in the object store once
            self.inputs[dirs] = self.ray.put(pack_inputs(kind, cfg))
        ref: Hashable = self.task.remote(kind, target, cfg, threads, self.expected,
                                         self.inputs[dirs])
        return ref

    def wait(self, handles: Sequence[Hashable], timeout: float) -> list[Hashable]:
        ready, _ = self.ray.wait(list(handles), num_returns=1, timeout=timeout)
        return list(ready)

    def result(self, key: str, handle: Hashable) -> dict[str, Any]:
        ex = self.ray.exceptions
        try:
            res: dict[str, Any] = self.ray.get(handle)
        except ex.RuntimeEnvSetupError as e:
            raise UserError(f"Ray could not set up the sweep's environment on a worker: "
                            f"{_line(e, last=True)}") from None
        except ex.RayTaskError as e:
            raise UserError(f"a Ray worker could not run the sweep's task: "
                            f"{_line(e, last=True)}") from None
        except ex.RayError as e:
            raise Lost(_line(e)) from None
        if "fatal" in res:
            raise UserError(res["fatal"])
        kind, _, cfg, _, _ = self.jobs[key]
        if res["ok"]:
            land_run(Path(key).parent, Path(key).name,
                     restore_inputs(kind, res.pop("files"), cfg))
        return res

    def cpus(self) -> float:
        return float(sum(n["Resources"].get("CPU", 0) for n in self.ray.nodes() if n["Alive"]))

    def cancel(self, handles: Sequence[Hashable]) -> None:
        for h in handles:
            try:
                self.ray.cancel(h, force=True)
            except Exception:  # already finished, or its node gone
                pass


def runtime_env(torch_threads: int) -> dict[str, Any]:
    """What the sweep ships to the cluster: this package, its thread count, its commit."""
    return {"py_modules": [str(PACKAGE)], "excludes": ["__pycache__", "*.pyc"],
            "env_vars": {"OMP_NUM_THREADS": str(torch_threads),
                         "PEGEXPLORE_COMMIT": git_commit()}}


def check_workers(ray: Any, expected: Mapping[str, str]) -> int:
    """Check every live worker node with CPUs (:func:`version_mismatch`); their number."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    nodes = [n for n in ray.nodes() if n["Alive"] and n["Resources"].get("CPU", 0) > 0]
    if not nodes:
        raise UserError("the Ray cluster has no CPUs: start a worker node with `ray start "
                        "--address=HEAD:PORT --num-cpus=N` (docs/cluster.md)")
    probe = ray.remote(num_cpus=0, max_retries=0)(installed_versions)
    refs = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
        n["NodeID"], soft=False)).remote() for n in nodes]
    for node, ref in zip(nodes, refs, strict=True):
        where = f"worker node {node['NodeManagerAddress']}"
        try:
            got = ray.get(ref, timeout=600)
        except ray.exceptions.RuntimeEnvSetupError as e:
            raise UserError(f"Ray could not set up the sweep's environment on {where}: "
                            f"{_line(e, last=True)}") from None
        except ray.exceptions.RayTaskError as e:
            raise UserError(f"{where} could not run the sweep's code: "
                            f"{_line(e, last=True)}") from None
        except ray.exceptions.RayError:  # lost meanwhile: its runs go elsewhere
            continue
        bad = version_mismatch(expected, got, where)
        if bad:
            raise UserError(bad)
    return len(nodes)


def connect_ray(ray: Any, address: str, workers: int, torch_threads: int) -> bool:
    """``ray.init`` unless already connected; whether this call connected."""
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False,
                              "runtime_env": runtime_env(torch_threads)}
    if address != "local":
        try:
            ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError, ray.exceptions.RayError) as e:
            raise UserError(f"cannot connect to the Ray cluster at {address}: "
                            f"{AUTH_HINT if _refused(e) else _line(e)}") from None
        return True
    saved = os.environ.get("PYTHONPATH")  # a private instance: its workers get this sys.path
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    try:
        ray.init(address="local", num_cpus=workers, **kwargs)
    finally:
        if saved is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = saved
    return True


def ray_results(jobs: Mapping[str, Job], address: str, workers: int, torch_threads: int,
                retries: int, patience: float) -> Iterator[dict[str, Any]]:
    """The reports of ``jobs`` (run directory -> job) run on the Ray cluster at ``address``
    (the options of :class:`pegexplore.workbook.sweep.SweepConfig`), each run landed in its
    directory before its report is yielded."""
    if not jobs:
        return
    try:
        import ray
    except ImportError:
        raise UserError("the ray backend needs the optional extra: "
                        "pip install -e .[ray]") from None
    started = connect_ray(ray, address, workers, torch_threads)
    try:
        expected = installed_versions()
        check_workers(ray, expected)
        backend = RayBackend(ray, jobs, expected)
        for key, res in drive(list(jobs), backend, retries, patience):
            yield {**res, "path": key, "config": jobs[key][2]}
    finally:
        if started:
            ray.shutdown()
