"""Sweeps: expansion and validation, skipping complete runs, crashes, Ray, kill and resume.

Most tests use a tiny run kind defined here (``fake``), registered in ``sweep_spec.RUN_KINDS`` for
the test; worker processes import it from this module (loky and our local Ray instance carry
``sys.path`` over). The kill-and-resume test runs real exploration runs in a real sweep
process.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pegexplore.cli.main import main
from pegexplore.config import Config, ConfigError, require
from pegexplore.io import atomic_write_json
from pegexplore.rundir import is_complete, mark_complete, prepare, run_dir
from pegexplore.workbook import sweep, sweep_spec

# -- a tiny run kind ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class FakeInner(Config):
    """Nested part of the fake config."""

    y: float = 0.0
    """An offset."""


@dataclasses.dataclass(frozen=True)
class FakeConfig(Config):
    """A run that computes x * seed + inner.y."""

    seed: int = 0
    """Seed."""
    x: float = 1.0
    """A factor."""
    fail: bool = False
    """Raise instead of finishing."""
    sleep: float = 0.0
    """Seconds to sleep."""
    inner: FakeInner = dataclasses.field(default_factory=FakeInner)
    """Nested."""

    def check(self) -> None:
        require(self.x >= 0, "x", "a number >= 0", self.x)


def run_in(root: Path, cfg: FakeConfig) -> Path:
    path = run_dir(root, "fake", cfg)
    if is_complete(path):
        return path
    prepare(path, cfg)
    if cfg.fail:
        raise RuntimeError(f"fake failure x={cfg.x}")
    time.sleep(cfg.sleep)
    atomic_write_json(path / "result.json",
                      {"value": cfg.x * cfg.seed + cfg.inner.y, "pid": os.getpid()})
    mark_complete(path)
    return path


@pytest.fixture
def fake_kind(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sweep_spec.RUN_KINDS, "fake", (FakeConfig, run_in))


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


SPEC = """
kind = "fake"
seeds = [0, 1, 2]
[base]
sleep = 0.0
[grid]
x = [1.0, 2.0]
"inner.y" = [0.0, 10.0]
"""

# -- expansion and validation ---------------------------------------------------------------


def test_expand_is_the_grid_product_times_the_seeds(fake_kind: None, tmp_path: Path) -> None:
    spec = sweep_spec.load_sweep(write(tmp_path / "s.toml", SPEC))
    assert spec.name == "s" and spec.kind == "fake"
    configs = sweep_spec.expand(spec)
    assert len(configs) == 2 * 2 * 3
    combos = {(c.x, c.inner.y, c.seed) for c in configs}  # type: ignore[attr-defined]
    assert combos == {(x, y, s) for x in (1.0, 2.0) for y in (0.0, 10.0) for s in (0, 1, 2)}
    assert len({c.hash() for c in configs}) == 12
    # nested-table spelling of the same grid gives the same configs
    nested = SPEC.replace('"inner.y" = [0.0, 10.0]', "inner.y = [0.0, 10.0]")
    again = sweep_spec.expand(sweep_spec.load_sweep(write(tmp_path / "t.toml", nested)))
    assert [c.hash() for c in again] == [c.hash() for c in configs]


def test_default_kind_is_explore() -> None:
    assert sweep_spec.parse_sweep({"seeds": [0]}).kind == "explore"


def test_ddpg_kind_expands() -> None:
    spec = sweep_spec.parse_sweep({"kind": "ddpg", "seeds": [0, 1],
                                   "grid": {"noise": ["normal_0.2", "ou_0.2"]}})
    configs = sweep_spec.expand(spec)
    assert type(configs[0]).__name__ == "DDPGConfig" and len(configs) == 4


@pytest.mark.parametrize(("text", "message"), [
    ('kind = "nope"\nseeds = [0]', "kind='nope' is invalid"),
    ('kind = "fake"\nseeds = [0]\ncolour = 1', "unknown key"),
    ('kind = "fake"\nseeds = []', "seeds"),
    ('kind = "fake"\nseeds = [0, 0]', "without repeats"),
    ('kind = "fake"\nseeds = [0]\n[grid]\nx = []', "grid.x"),
    ('kind = "fake"\nseeds = [0]\n[grid]\nx = 1.0', "grid.x"),
    ('kind = "fake"\nseeds = [0]\n[grid]\nseed = [1, 2]', "grid.seed"),
    ('kind = "fake"\nseeds = [0]\n[base]\nsize = 3', "unknown field"),
    ('kind = "fake"\nseeds = [0]\n[grid]\nx = [1.0, -1.0]', "x=-1.0 is invalid"),
])
def test_bad_sweep_files_fail_before_any_run(fake_kind: None, tmp_path: Path, text: str,
                                             message: str) -> None:
    f = write(tmp_path / "bad.toml", text)
    with pytest.raises(ConfigError, match=message):
        sweep_spec.expand(sweep_spec.load_sweep(f))
    assert main(["sweep", str(f), "--out", str(tmp_path / "runs")]) == 2
    assert not (tmp_path / "runs").exists()


def test_sweep_options_are_validated() -> None:
    with pytest.raises(ConfigError, match="workers"):
        sweep.SweepConfig(workers=0)
    with pytest.raises(ConfigError, match="backend"):
        sweep.SweepConfig(backend="slurm")  # type: ignore[arg-type]


# -- running --------------------------------------------------------------------------------


def values(runs: list[Path]) -> list[float]:
    return [json.loads((p / "result.json").read_text())["value"] for p in runs]


def test_sweep_runs_in_two_processes_and_skips_complete_runs(fake_kind: None,
                                                              tmp_path: Path) -> None:
    spec = sweep_spec.load_sweep(write(tmp_path / "s.toml", SPEC.replace("sleep = 0.0",
                                                                         "sleep = 0.2")))
    opts = sweep.SweepConfig(workers=2, progress=False)
    res = sweep.run_sweep(spec, tmp_path / "runs", opts)
    assert res.skipped == 0 and res.failures == [] and len(res.runs) == 12
    assert all(is_complete(p) for p in res.runs)
    expected = [c.x * c.seed + c.inner.y for c in sweep_spec.expand(spec)]  # type: ignore[attr-defined]
    assert values(res.runs) == expected
    pids = {json.loads((p / "result.json").read_text())["pid"] for p in res.runs}
    assert os.getpid() not in pids and len(pids) == 2  # two worker processes did the work
    stamps = [(p / "complete.json").stat().st_mtime_ns for p in res.runs]
    again = sweep.run_sweep(spec, tmp_path / "runs", opts)
    assert again.skipped == 12
    assert [(p / "complete.json").stat().st_mtime_ns for p in again.runs] == stamps
    manifest = json.loads((tmp_path / "runs" / "sweep-s.json").read_text())
    assert [r["path"] for r in manifest["runs"]] == [p.name for p in res.runs]


def test_a_crashing_run_is_reported_and_the_sweep_goes_on(fake_kind: None, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    f = write(tmp_path / "crash.toml", 'kind = "fake"\nseeds = [0, 1]\n[grid]\n'
              "fail = [false, true]\nx = [3.0]\n")
    root = tmp_path / "runs"
    assert main(["sweep", str(f), "--out", str(root), "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "run failed: RuntimeError: fake failure x=3.0" in err and '"fail": true' in err
    failures = json.loads((root / "sweep-crash-failures.json").read_text())
    assert len(failures) == 2
    assert all(f["config"]["fail"] and "RuntimeError" in f["error"] for f in failures)
    assert all(not is_complete(f["path"]) for f in failures)
    done = sweep.load_runs(root, "fake")
    assert len(done) == 2 and not done["fail"].any()
    assert set(done["seed"]) == {0, 1} and (done["x"] == 3.0).all()
    assert {"inner.y", "path", "hash"} <= set(done.columns)
    assert len(sweep.load_runs(root, "fake", complete_only=False)) == 4
    assert len(sweep.load_runs(root, "fake", sweep="crash")) == 2


def test_one_worker_runs_in_process(fake_kind: None, tmp_path: Path) -> None:
    spec = sweep_spec.parse_sweep({"kind": "fake", "seeds": [5], "grid": {"x": [1.0, 2.0]}})
    res = sweep.run_sweep(spec, tmp_path, sweep.SweepConfig(workers=1, progress=False))
    assert values(res.runs) == [5.0, 10.0]


def test_sweeps_share_one_pool_and_a_shared_run_runs_once(fake_kind: None,
                                                          tmp_path: Path) -> None:
    a = sweep_spec.parse_sweep({"kind": "fake", "seeds": [0, 1], "base": {"sleep": 0.1},
                                "grid": {"x": [1.0, 2.0]}})
    a = dataclasses.replace(a, name="a")
    b = dataclasses.replace(sweep_spec.parse_sweep({"kind": "fake", "seeds": [1, 2],
                                                    "base": {"sleep": 0.1},
                                                    "grid": {"x": [2.0], "fail": [False, True]}}),
                            name="b")
    opts = sweep.SweepConfig(workers=2, progress=False)
    ra, rb = sweep.run_sweeps([a, b], tmp_path, opts)
    assert len(ra.runs) == 4 and len(rb.runs) == 4 and ra.failures == []
    shared = {str(p) for p in set(ra.runs) & set(rb.runs)}  # x=2, seed=1, no fail: in both
    assert len(shared) == 1 and shared <= set(ra.seconds) and shared <= set(rb.seconds)
    assert len(set(ra.seconds) | set(rb.seconds)) == 7  # 8 runs asked for, 7 distinct
    assert len(rb.failures) == 2 and all(f["config"]["fail"] for f in rb.failures)
    assert json.loads((tmp_path / "sweep-a-failures.json").read_text()) == []
    assert len(json.loads((tmp_path / "sweep-b-failures.json").read_text())) == 2
    pids = {json.loads((p / "result.json").read_text())["pid"]
            for p in ra.runs + rb.runs if is_complete(p)}
    assert len(pids) <= 2 and os.getpid() not in pids  # one pool of two workers for both
    again_a, again_b = sweep.run_sweeps([a, b], tmp_path, opts)
    assert again_a.skipped == 4 and again_b.skipped == 2


@pytest.mark.ray
@pytest.mark.slow  # a Ray instance's start-up: minutes on a loaded 2-core machine
def test_ray_backend_on_a_local_instance(fake_kind: None, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("ray")
    # the raylet waits 15 s for its agents by default, too short on a loaded 2-core machine
    monkeypatch.setenv("RAY_agent_register_timeout_ms", "120000")
    spec = sweep_spec.parse_sweep({"kind": "fake", "seeds": [0, 1], "base": {"sleep": 0.1},
                                   "grid": {"x": [1.0, 2.0], "fail": [False, True]}})
    opts = sweep.SweepConfig(backend="ray", address="local", workers=2, progress=False)
    res = sweep.run_sweep(spec, tmp_path, opts)
    assert len(res.runs) == 8 and len(res.failures) == 4
    ok = [p for p in res.runs if is_complete(p)]
    assert sorted(values(ok)) == [0.0, 0.0, 1.0, 2.0]
    pids = {json.loads((p / "result.json").read_text())["pid"] for p in ok}
    assert os.getpid() not in pids


# -- kill -9 and resume, on real exploration runs ---------------------------------------------

KILL_SPEC = """
kind = "explore"
seeds = [0, 1, 2]
[base]
task = "A"
method = "ours"
episodes = 4
random_episodes = 2
episode_steps = 40
planner_max_evals = 30
[base.learner]
n_heads = 3
hidden = 16
batch_size = 2
n_samples = 20
act_samples = 20
[grid]
steer_noise_std = [0.0, 0.1]
"""

RESULT_FILES = ("episodes.csv", "transitions.npz", "waypoints.npz")


def snapshot(root: Path) -> dict[str, bytes]:
    """Every result file of every complete run, by relative path."""
    return {f"{d.name}/{n}": (d / n).read_bytes() for d in sorted(root.glob("explore-*"))
            if is_complete(d) for n in RESULT_FILES}


def test_kill_minus_nine_and_resume_loses_nothing(tmp_path: Path) -> None:
    f = write(tmp_path / "kill.toml", KILL_SPEC)
    spec = sweep_spec.load_sweep(f)
    n = len(sweep_spec.expand(spec))
    reference = sweep.run_sweep(spec, tmp_path / "ref", sweep.SweepConfig(workers=1,
                                                                          progress=False))
    assert not reference.failures
    root = tmp_path / "runs"
    cmd = [sys.executable, "-m", "pegexplore.cli", "sweep", str(f), "--out", str(root),
           "--workers", "2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not any(is_complete(d) for d in root.glob("explore-*")):
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait()
    done_before = snapshot(root)
    assert 0 < len(done_before) < n * len(RESULT_FILES)
    markers = {d.name: (d / "complete.json").read_bytes() for d in root.glob("explore-*")
               if is_complete(d)}
    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(markers)} already complete" in resumed.stderr
    after = snapshot(root)
    assert len(after) == n * len(RESULT_FILES)
    for name, marker in markers.items():  # complete runs were not touched
        assert (root / name / "complete.json").read_bytes() == marker
    assert {k: v for k, v in after.items() if k in done_before} == done_before
    assert after == snapshot(tmp_path / "ref")  # same results as an uninterrupted sweep
    assert not [p for p in root.rglob("*") if p.name.endswith(".tmp")]
