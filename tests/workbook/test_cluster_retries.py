"""The Ray path's bookkeeping without a cluster: lost runs resubmitted and counted, a cluster
left without CPUs, the version check's message (pegexplore.workbook.cluster)."""

from __future__ import annotations

import dataclasses
import importlib.metadata
from collections.abc import Hashable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

import pegexplore
from pegexplore.config import Config
from pegexplore.errors import UserError
from pegexplore.rundir import is_complete, mark_complete, prepare, run_dir
from pegexplore.workbook import cluster, jobs, sweep, sweep_spec


@dataclasses.dataclass(frozen=True)
class TinyConfig(Config):
    """A run that only marks itself complete."""

    seed: int = 0
    """Seed."""
    x: float = 1.0
    """A factor."""


def run_in(root: Path, cfg: TinyConfig) -> Path:
    path = prepare(run_dir(root, "tiny", cfg), cfg)
    mark_complete(path)
    return path


class FakeBackend:
    """Finishes one run per wait, losing each key's first ``lose[key]`` attempts; reports
    ``cpu_after`` CPUs once ``stall_after`` runs have finished (then nothing finishes)."""

    def __init__(self, lose: Mapping[str, int] | None = None, stall_after: int | None = None,
                 run: Any = None):
        self.lose = dict(lose or {})
        self.stall_after = stall_after
        self.submitted: list[str] = []
        self.cancelled: list[Hashable] = []
        self.finished = 0
        self.run = run

    def submit(self, key: str) -> Hashable:
        self.submitted.append(key)
        return (key, len(self.submitted))

    def wait(self, handles: Sequence[Hashable], timeout: float) -> list[Hashable]:
        if self.stall_after is not None and self.finished >= self.stall_after:
            return []
        return [handles[0]]

    def result(self, key: str, handle: Hashable) -> dict[str, Any]:
        self.finished += 1
        if self.lose.get(key, 0) > 0:
            self.lose[key] -= 1
            raise cluster.Lost(f"node of {key} died")
        return self.run(key) if self.run else {"ok": True, "seconds": 0.0}

    def cpus(self) -> float:
        return 0.0 if self.stall_after is not None else 1.0

    def cancel(self, handles: Sequence[Hashable]) -> None:
        self.cancelled.extend(handles)


def test_a_lost_run_is_resubmitted_and_every_run_reported_once() -> None:
    backend = FakeBackend(lose={"b": 2})
    out = dict(cluster.drive(["a", "b", "c"], backend, retries=2, patience=10))
    assert sorted(out) == ["a", "b", "c"] and all(r["ok"] for r in out.values())
    assert {k: r["attempts"] for k, r in out.items()} == {"a": 1, "b": 3, "c": 1}
    assert sorted(backend.submitted) == ["a", "b", "b", "b", "c"]
    assert backend.cancelled == []


def test_a_run_lost_more_often_than_its_retries_is_a_failure() -> None:
    out = dict(cluster.drive(["a", "b"], FakeBackend(lose={"a": 5}), retries=1, patience=10))
    assert out["b"]["ok"] and not out["a"]["ok"]
    assert out["a"]["attempts"] == 2 and "lost 2 time(s)" in out["a"]["error"]
    assert "node of a died" in out["a"]["error"]


def test_a_cluster_left_without_cpus_stops_after_its_patience() -> None:
    backend = FakeBackend(stall_after=1)
    now = [0.0]

    def clock() -> float:
        now[0] += 7.0
        return now[0]

    got = []
    with pytest.raises(UserError, match=r"no CPUs for 30 s .* 2 run\(s\) not done") as e:
        for key, _ in cluster.drive(["a", "b", "c"], backend, retries=2, patience=30,
                                    clock=clock):
            got.append(key)
    assert "\n" not in str(e.value)
    assert got == ["a"]  # the run finished before is kept
    assert sorted(h[0] for h in backend.cancelled) == ["b", "c"]  # type: ignore[index]
    assert now[0] >= 30


def test_the_version_check_names_the_package_and_both_versions() -> None:
    here = cluster.installed_versions()
    assert set(here) == {*cluster.PINNED, "pegexplore"}
    assert here["torch"] == importlib.metadata.version("torch")
    assert cluster.version_mismatch(here, dict(here), "worker node w1") is None
    msg = cluster.version_mismatch(here, {**here, "numpy": "1.0.0"}, "worker node w1")
    assert msg is not None and "\n" not in msg
    assert msg.startswith("worker node w1: numpy 1.0.0, the driver has " + here["numpy"])
    assert "torch" not in msg
    gone = {k: v for k, v in here.items() if k != "pymunk"}
    assert "pymunk missing, the driver has" in (cluster.version_mismatch(here, gone, "n") or "")


def test_the_source_digest_follows_the_package_source(tmp_path: Path) -> None:
    (tmp_path / "a.py").write_text("x = 1\n")
    first = cluster.source_digest(tmp_path)
    (tmp_path / "notes.txt").write_text("not source")
    assert cluster.source_digest(tmp_path) == first
    (tmp_path / "a.py").write_text("x = 2\n")
    assert cluster.source_digest(tmp_path) != first


def test_the_shipped_runtime_env_is_this_package_without_caches() -> None:
    env = cluster.runtime_env(torch_threads=3)
    assert env["py_modules"] == [str(Path(pegexplore.__file__).resolve().parent)]
    assert "__pycache__" in env["excludes"] and env["env_vars"]["OMP_NUM_THREADS"] == "3"


def test_a_sweep_reports_its_retried_runs(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sweep_spec.RUN_KINDS, "tiny", (TinyConfig, run_in))
    def fake_ray_results(todo: Mapping[str, jobs.Job], address: str, workers: int,
                         torch_threads: int, retries: int,
                         patience: float) -> Iterator[dict[str, Any]]:
        keys = list(todo)

        def run(key: str) -> dict[str, Any]:
            return jobs.run_one(*todo[key])

        backend = FakeBackend(lose={keys[0]: 1, keys[2]: 2}, run=run)
        for key, res in cluster.drive(keys, backend, retries, patience):
            yield {**res, "path": key}

    monkeypatch.setattr(cluster, "ray_results", fake_ray_results)
    spec = sweep_spec.parse_sweep({"kind": "tiny", "seeds": [0, 1], "grid": {"x": [1.0, 2.0]}})
    said: list[str] = []
    res = sweep.run_sweep(spec, tmp_path, sweep.SweepConfig(backend="ray", progress=False),
                          log=said.append)
    assert res.retried == 3 and res.failures == [] and all(is_complete(p) for p in res.runs)
    assert said[-1].endswith("4 run(s) landed in " + str(tmp_path) +
                             ", 3 retried after a lost Ray worker or node")


class StandInRay:
    """The few calls RayBackend makes, answered from a table of results (ray.exceptions are
    Ray's own); no cluster."""

    def __init__(self, answers: dict[str, Any]):
        self.answers = answers
        self.exceptions = pytest.importorskip("ray.exceptions")

    def remote(self, **options: Any) -> Any:
        ray = self

        class Task:
            def remote(self, kind: str, target: Any, cfg: dict[str, Any], *rest: Any) -> str:
                return str(cfg["x"])

        assert options == {"num_cpus": 1, "max_retries": 0}  # retries are drive()'s
        return lambda fn: Task() if fn is cluster.run_on_worker else ray

    def put(self, value: Any) -> Any:
        return value

    def get(self, handle: str) -> Any:
        answer = self.answers[handle]
        if isinstance(answer, BaseException):
            raise answer
        return answer


def test_the_ray_backend_sorts_ray_errors_into_lost_runs_and_fatal_ones(tmp_path: Path) -> None:
    ex = pytest.importorskip("ray.exceptions")
    cfgs = {x: TinyConfig(x=x) for x in (1.0, 2.0, 3.0, 4.0, 5.0)}
    todo = {str(run_dir(tmp_path / "driver", "tiny", c)): ("tiny", (__name__, "TinyConfig",
                                                                      "run_in"),
                                                             c.to_dict(), str(tmp_path), 1)
            for c in cfgs.values()}
    done = jobs.run_one(*todo[next(iter(todo))][:3], str(tmp_path / "worker"), 1)
    from pegexplore.workbook.transfer import pack_run

    answers = {"1.0": {"ok": True, "seconds": 1.0, "files": pack_run(done["path"])},
               "2.0": ex.NodeDiedError("the node running the task died"),
               "3.0": ex.RayTaskError("execute", "Traceback\nModuleNotFoundError: no "
                                      "pegexplore.workbook.cluster", ModuleNotFoundError("x")),
               "4.0": ex.RuntimeEnvSetupError("pip failed"),
               "5.0": {"ok": False, "fatal": "worker node w: torch 1, the driver has 2"}}
    backend = cluster.RayBackend(StandInRay(answers), todo, {})
    keys = list(todo)
    handles = [backend.submit(k) for k in keys]
    res = backend.result(keys[0], handles[0])
    assert res["ok"] and "files" not in res and is_complete(keys[0])  # landed on the driver
    with pytest.raises(cluster.Lost, match="the node running the task died"):
        backend.result(keys[1], handles[1])
    with pytest.raises(UserError, match="could not run the sweep's task: ModuleNotFound"):
        backend.result(keys[2], handles[2])
    with pytest.raises(UserError, match="environment on a worker: pip failed"):
        backend.result(keys[3], handles[3])
    with pytest.raises(UserError, match="torch 1, the driver has 2"):
        backend.result(keys[4], handles[4])


@pytest.mark.parametrize("error, says", [
    ("auth", "set RAY_AUTH_MODE=token"),
    (RuntimeError("Failed to connect to GCS at 10.0.0.1:6379.\nray.exceptions.Authentication"
                  "Error: RPC error: InvalidAuthToken: Authentication token is missing"),
     "set RAY_AUTH_MODE=token"),
    (ConnectionError("Could not find any running Ray instance.\nmore"),
     "Could not find any running Ray instance.$")])
def test_a_refused_connection_is_one_line_naming_the_fix(error: Any, says: str) -> None:
    ex = pytest.importorskip("ray.exceptions")
    if error == "auth":
        error = ex.AuthenticationError("RPC error: InvalidAuthToken")

    def init(**kwargs: Any) -> None:
        raise error

    ray = type("NoCluster", (), {"exceptions": ex, "init": staticmethod(init),
                                 "is_initialized": staticmethod(lambda: False)})
    with pytest.raises(UserError, match=f"^cannot connect to the Ray cluster at h:1: .*{says}") \
            as got:
        cluster.connect_ray(ray, "h:1", 1, 1)
    assert "\n" not in str(got.value)
