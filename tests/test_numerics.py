"""Portable numerics (:mod:`pegexplore.numerics`): a run's numbers do not depend on the kernel
paths the machine would pick by itself; the mode is checked, recorded, and kept out of the
config hash."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pegexplore import numerics
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.rundir import prepare, read_config, run_hash

LIB = Path(numerics.__file__).resolve().parents[1]

SHORT_RUN = ["--set", "task=A", "--set", "method=ours", "--set", "seed=3",
             "--set", "episodes=3", "--set", "random_episodes=1",
             "--set", "planner_max_evals=30", "--set", "learner.hidden=16",
             "--set", "learner.n_heads=4", "--set", "learner_preset=literal"]
"""A short run that takes every float path of a long one: random and planned episodes,
gradient steps, the planner, acting, the health probes."""

LOWER_MACHINE = {
    # what a machine with only the x86-64 baseline (and FMA) would pick by itself: ATen's
    # default kernels, MKL and oneDNN without AVX, numpy without its dispatched SIMD targets,
    # the SSE4.2 OpenBLAS kernels. Not glibc's libm: it takes its FMA variants on any CPU
    # with FMA, and forcing the others (GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,-AVX)
    # changes portable mode's numbers (docs/reproducibility.md).
    "ATEN_CPU_CAPABILITY": "default",
    "MKL_CBWR": "COMPATIBLE",
    "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",
    "ONEDNN_MAX_CPU_ISA": "SSE41",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Nehalem",
}


def _explore(out: Path, mode: str, extra: dict[str, str] | None = None) -> tuple[str, dict]:
    """The short run in a fresh process with ``PEGEXPLORE_NUMERICS=mode`` and ``extra`` in
    its environment: (digest of episodes.csv, transitions.npz, waypoints.npz, provenance)."""
    env = {k: v for k, v in os.environ.items() if k not in numerics.KNOBS}
    env.update({"PEGEXPLORE_NUMERICS": mode, "PYTHONPATH": str(LIB), "OMP_NUM_THREADS": "1",
                **(extra or {})})
    subprocess.run([sys.executable, "-m", "pegexplore.cli", "explore", *SHORT_RUN, "--quiet",
                    "--out", str(out)], env=env, check=True, capture_output=True, text=True)
    (run,) = out.glob("explore-*")
    digest = hashlib.sha256()
    for name in ("episodes.csv", "transitions.npz", "waypoints.npz"):
        digest.update((run / name).read_bytes())
    return digest.hexdigest(), json.loads((run / "config.json").read_text())["provenance"]


def test_portable_run_is_the_run_a_lower_machine_computes(tmp_path) -> None:
    """The same short run in portable mode, once with the paths this machine picks by itself
    and once with every library forced down to the baseline instruction set, gives the same
    bytes; a portable mode that pinned nothing would compute the first with this machine's
    AVX2/AVX-512 kernels and fail."""
    mine, prov = _explore(tmp_path / "here", "portable")
    lower, low_prov = _explore(tmp_path / "lower", "portable", LOWER_MACHINE)
    assert mine == lower
    assert prov["numerics"] == low_prov["numerics"] == "portable"
    assert prov["portable_in_effect"] is low_prov["portable_in_effect"] is (
        prov["cpu_fma"] is not False)
    assert prov["torch_cpu_capability"] == "DEFAULT" and prov["numpy_simd"] == []
    assert prov["env"]["MKL_CBWR"] == "COMPATIBLE" and prov["cpu_model"]


def test_native_mode_leaves_the_libraries_their_own_paths(tmp_path) -> None:
    _, prov = _explore(tmp_path, "native")
    assert prov["numerics"] == "native" and "portable_in_effect" not in prov
    assert not set(numerics.PORTABLE_ENV) & set(prov["env"])


def test_apply_sets_the_pins_and_reports_contradictions() -> None:
    portable = {"PEGEXPLORE_NUMERICS": "portable"}
    assert numerics.apply(portable, loaded=set()) == []
    assert portable == {"PEGEXPLORE_NUMERICS": "portable", **numerics.PORTABLE_ENV}
    for native in ({"PEGEXPLORE_NUMERICS": "native"}, {}):  # native is the default
        before = dict(native)
        assert numerics.apply(native, loaded={"numpy"}) == [] and native == before
    (bad,) = numerics.apply({"PEGEXPLORE_NUMERICS": "fast"}, loaded=set())
    assert "'fast' is invalid" in bad and "portable, native" in bad
    (clash,) = numerics.apply({**portable, "ATEN_CPU_CAPABILITY": "avx2"}, loaded=set())
    assert "ATEN_CPU_CAPABILITY=default" in clash and "ATEN_CPU_CAPABILITY=avx2" in clash
    (late,) = numerics.apply({"PEGEXPLORE_NUMERICS": "portable"}, loaded={"torch", "json"})
    assert "torch imported before pegexplore" in late
    inherited = dict(portable)  # a worker process: the variables were there already
    assert numerics.apply(inherited, loaded={"numpy", "torch"}) == []


def test_bad_mode_is_a_one_line_error_before_any_run(tmp_path) -> None:
    env = {**os.environ, "PEGEXPLORE_NUMERICS": "fast", "PYTHONPATH": str(LIB)}
    proc = subprocess.run([sys.executable, "-m", "pegexplore.cli", "explore", *SHORT_RUN,
                           "--out", str(tmp_path)], env=env, capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "PEGEXPLORE_NUMERICS" in proc.stderr
    assert not list(tmp_path.iterdir())


def test_provenance_is_recorded_outside_the_config_hash(tmp_path) -> None:
    cfg = ExplorationConfig(task="A", method="ours", seed=0, episodes=100,
                            learner={"lr": 3e-4}, learner_preset="literal")
    path = prepare(tmp_path / f"explore-{cfg.hash()}", cfg)
    stored = json.loads((path / "config.json").read_text())
    assert set(stored["provenance"]) >= {"numerics", "env", "torch_cpu_capability",
                                         "cpu_model", "cpu_fma", "numpy_simd"}
    assert read_config(path) == cfg.to_dict() and run_hash(path) == cfg.hash() == "d92ab823484f"


@pytest.mark.parametrize("mode", ["portable", "native"])
def test_provenance_names_the_mode_in_effect(mode, monkeypatch) -> None:
    monkeypatch.setenv("PEGEXPLORE_NUMERICS", mode)
    assert numerics.provenance()["numerics"] == mode


def test_bench_suite_measures_both_modes_in_their_own_processes() -> None:
    from pegexplore.benchmarks import BenchConfig
    from pegexplore.benchmarks import numerics as suite

    out = suite.run(BenchConfig(suite="numerics", numerics_episodes=2))
    assert out["portable_capability"] == "DEFAULT"
    assert out["native_capability"] == numerics_capability_native()
    assert out["portable_steps"] > 0 and out["native_steps"] > 0
    assert out["portable_cost_cpu"] == round(out["portable_cpu_s"] / out["native_cpu_s"], 3)


def numerics_capability_native() -> str:
    """The ATen capability this machine picks by itself (asked in a native process)."""
    env = {k: v for k, v in os.environ.items() if k not in numerics.KNOBS}
    env.update({"PEGEXPLORE_NUMERICS": "native", "PYTHONPATH": str(LIB)})
    code = "import pegexplore, torch; print(torch.backends.cpu.get_cpu_capability())"
    return subprocess.run([sys.executable, "-c", code], env=env, check=True,
                          capture_output=True, text=True).stdout.strip()
