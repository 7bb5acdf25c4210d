"""Sweeps on a real two-node Ray cluster whose worker nodes do not share the driver's disk.

A head node without CPUs (the driver's) and worker nodes started on this machine, each inside
a private mount namespace with a tmpfs over the sweep's output folder and its own address
(127.0.0.2, 127.0.0.3): what a worker writes there the driver never sees, as on a second
machine. Worker nodes get no PYTHONPATH: they import only the code the sweep ships. Every
process of a node lives in its namespace, which is how a node is killed and the cluster torn
down (nothing else on the machine is touched). Skipped where ``unshare`` is not allowed.

The cluster runs with Ray's token authentication on (``RAY_AUTH_MODE=token``) and a token of
its own, given to every node and to the sweep command by ``RAY_AUTH_TOKEN_PATH``: Ray 2.60's
``ray start --head`` turns token mode on by itself when ``~/.ray/auth_token`` exists (any
local ``ray.init()`` writes one), while ``ray start --address`` does not, so a worker started
with the mode unset is refused by the head. Naming the mode and the token makes the cluster
independent of what the user's ``~/.ray`` holds.
"""

from __future__ import annotations

import os
import secrets
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from pegexplore.rundir import is_complete
from pegexplore.workbook import sweep, sweep_spec

pytestmark = [pytest.mark.slow, pytest.mark.ray]

RAY = Path(sys.executable).parent / "ray"
SPEC = """
kind = "explore"
seeds = [0, 1, 2]
[base]
task = "A"
method = "ours"
episodes = {episodes}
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
PROVENANCE = {"complete.json", "timings.csv"}  # wall times, commit: differ run to run
FAST_HEALTH_CHECK = {"RAY_health_check_initial_delay_ms": "0",
                     "RAY_health_check_period_ms": "500",
                     "RAY_health_check_timeout_ms": "1000",
                     "RAY_health_check_failure_threshold": "4"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _namespace(pid: int) -> str:
    return os.readlink(f"/proc/{pid}/ns/mnt")


class NodeStartError(RuntimeError):
    """``ray start`` failed (on a loaded machine the raylet may give up on its agents)."""


class Node:
    """One ``ray start --block`` in its own mount namespace (tmpfs over ``hide``)."""

    def __init__(self, args: list[str], hide: list[Path], env: dict[str, str], log: Path):
        mounts = [f"mount -t tmpfs -o size=64m tmpfs {shlex.quote(str(d))}" for d in hide]
        script = " && ".join([*mounts, "exec " + shlex.join([str(RAY), "start", *args])])
        self.log = log
        with open(log, "wb") as out:
            self.proc = subprocess.Popen(
                ["unshare", "--mount", "--propagation", "private", "sh", "-c", script],
                env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        self.own = self.ns = _namespace(os.getpid())
        try:
            self._wait(log)
        except BaseException:  # a failed or interrupted start leaves nothing behind
            if self.ns != self.own:
                self.kill()
            else:
                self.proc.kill()
            raise

    def _wait(self, log: Path) -> None:
        own = self.own
        deadline = time.monotonic() + 30
        while self.ns == own:  # unshare has run once the child's namespace is not ours
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise NodeStartError(log.read_text()[-2000:])
            time.sleep(0.02)
            try:
                self.ns = _namespace(self.proc.pid)
            except OSError:
                pass
        deadline = time.monotonic() + 180
        while "Ray runtime started" not in log.read_text(errors="replace"):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise NodeStartError(log.read_text()[-2000:])
            time.sleep(0.2)

    def pids(self) -> list[int]:
        out = []
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    if _namespace(int(d.name)) == self.ns:
                        out.append(int(d.name))
                except OSError:
                    pass
        return out

    def kill(self) -> None:
        """SIGKILL every process of this node (the processes in its namespace)."""
        assert self.ns != self.own, "not this node's own namespace: nothing to kill"
        for _ in range(20):
            pids = self.pids()
            if not pids:
                break
            for pid in pids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.1)
        self.proc.wait(timeout=30)


class Cluster:
    """A head without CPUs; :meth:`worker` adds a 1-CPU node that cannot see ``hide``."""

    def __init__(self, base: Path):
        self.base = base
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.nodes: list[Node] = []
        token = base / "auth_token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        self.auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
        env = {**self._env(), **FAST_HEALTH_CHECK}
        self.head = self._start([
            "--head", f"--port={self.port}", "--node-ip-address=127.0.0.1", "--num-cpus=0",
            "--include-dashboard=false", "--disable-usage-stats",
            "--object-store-memory=100000000", f"--temp-dir={base / 'head'}", "--block"],
            [], env, "head")

    def _env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items()
               if k not in ("PYTHONPATH", "RAY_ADDRESS", "RAY_AUTH_TOKEN")}
        return {**env, **self.auth, "OMP_NUM_THREADS": "1",
                "RAY_worker_register_timeout_seconds": "300",
                "RAY_agent_register_timeout_ms": "120000"}  # agents are slow on a busy machine

    def client_env(self) -> dict[str, str]:
        """The environment of a command that connects to this cluster (its auth token)."""
        env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_TOKEN"}
        return {**env, **self.auth, "OMP_NUM_THREADS": "1"}

    def _start(self, args: list[str], hide: list[Path], env: dict[str, str],
               name: str) -> Node:
        for attempt in range(3):  # the raylet waits 15 s for its agents, which can be
            try:                  # slower to start on a busy machine: try again
                node = Node(args, hide, env, self.base / f"{name}-{attempt}.log")
            except NodeStartError as e:
                error = e
                continue
            self.nodes.append(node)
            return node
        reasons = {line.split("Check failed:", 1)[1].strip()[:200]
                   for f in self.base.glob("**/raylet.out")
                   for line in f.read_text(errors="replace").splitlines()
                   if "Check failed:" in line}
        raise NodeStartError(f"ray start {name} failed 3 times; the raylet said: "
                             f"{sorted(reasons) or 'nothing'}") from error

    def worker(self, ip: str, hide: list[Path]) -> tuple[Node, Path]:
        """A worker node on ``ip`` and the folder its runs' scratch folders go to."""
        scratch = self.base / f"scratch-{ip}"
        scratch.mkdir()
        env = {**self._env(), "TMPDIR": str(scratch)}
        node = self._start([f"--address={self.address}", f"--node-ip-address={ip}",
                            "--num-cpus=1", "--object-store-memory=100000000",
                            f"--temp-dir={self.base / ip}", "--disable-usage-stats",
                            "--block"], hide, env, ip)
        return node, scratch

    def stop(self) -> None:
        for node in reversed(self.nodes):
            node.kill()


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    if not shutil.which("unshare") or subprocess.run(
            ["unshare", "--mount", "--propagation", "private", "sh", "-c",
             f"mount -t tmpfs tmpfs {shlex.quote(str(tmp_path))}"],
            capture_output=True).returncode != 0:
        pytest.skip("needs `unshare --mount` and `mount -t tmpfs` (root or CAP_SYS_ADMIN) to "
                    "give a worker node its own filesystem")
    pytest.importorskip("ray")
    base = Path(tempfile.mkdtemp(prefix="pgx-ray-", dir="/tmp"))  # short: unix socket paths
    c: Cluster | None = None
    try:
        c = Cluster(base)
        yield c
    finally:
        if c is not None:
            c.stop()
        shutil.rmtree(base, ignore_errors=True)


def sweep_cmd(spec: Path, out: Path, cluster: Cluster) -> list[str]:
    return [sys.executable, "-m", "pegexplore.cli", "sweep", str(spec), "--out", str(out),
            "--backend", "ray", "--address", cluster.address]


def run_cli(spec: Path, out: Path, cluster: Cluster,
            timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(sweep_cmd(spec, out, cluster), capture_output=True, text=True,
                          timeout=timeout, env=cluster.client_env())


def run_files(root: Path) -> dict[str, bytes]:
    """Every file of every run directory under ``root`` but the provenance ones."""
    return {f"{d.name}/{f.name}": f.read_bytes() for d in sorted(root.glob("explore-*"))
            for f in sorted(d.iterdir()) if f.name not in PROVENANCE}


def test_runs_on_a_worker_without_the_drivers_disk_land_on_the_driver(
        cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    cluster.worker("127.0.0.2", hide=[out])
    f = tmp_path / "s.toml"
    f.write_text(SPEC.format(episodes=4))
    proc = run_cli(f, out, cluster)
    assert proc.returncode == 0, proc.stderr
    spec = sweep_spec.load_sweep(f)
    n = len(sweep_spec.expand(spec))
    runs = sorted(out.glob("explore-*"))
    assert len(runs) == n and all(is_complete(d) for d in runs)
    assert "0 retried" in proc.stderr
    ref = tmp_path / "ref"
    assert not sweep.run_sweep(spec, ref, sweep.SweepConfig(workers=1, progress=False)).failures
    assert run_files(out) == run_files(ref)  # every file but wall times and commit
    assert {p.name for d in runs for p in d.iterdir()} == {p.name for d in ref.glob("explore-*")
                                                           for p in d.iterdir()}
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no landing left over


def test_a_node_killed_mid_sweep_costs_only_its_run_in_flight(cluster: Cluster,
                                                              tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    doomed, scratch = cluster.worker("127.0.0.2", hide=[out])
    cluster.worker("127.0.0.3", hide=[out])
    f = tmp_path / "s.toml"
    f.write_text(SPEC.format(episodes=8))
    with open(tmp_path / "sweep.log", "w") as log:
        proc = subprocess.Popen(sweep_cmd(f, out, cluster), stdout=log,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True,
                                env=cluster.client_env())
    try:
        deadline = time.monotonic() + 240
        while not list(scratch.glob("pegexplore-run-*/runs/explore-*/config.json")):
            assert proc.poll() is None, (tmp_path / "sweep.log").read_text()
            assert time.monotonic() < deadline, "no run started on the doomed node"
            time.sleep(0.05)
        doomed.kill()  # a run is in flight there: its scratch folder has its config
        assert proc.wait(timeout=300) == 0, (tmp_path / "sweep.log").read_text()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    stderr = (tmp_path / "sweep.log").read_text()
    n = len(sweep_spec.expand(sweep_spec.load_sweep(f)))
    runs = sorted(out.glob("explore-*"))
    assert len(runs) == n and all(is_complete(d) for d in runs), stderr
    retried = int(stderr.rsplit(" retried after", 1)[0].rsplit(", ", 1)[-1])
    assert retried >= 1, stderr
