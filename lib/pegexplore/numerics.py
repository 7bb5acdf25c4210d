"""Numerics modes: whether a run's float results depend on the CPU family it ran on.

torch, MKL, oneDNN, numpy and numpy's OpenBLAS each pick their kernels for the instruction set
the CPU has (AVX-512 on one machine, AVX2 on another), and the kernels of different widths
round differently (another summation order, another polynomial), so the same config and seed
give other numbers on another CPU family. ``PEGEXPLORE_NUMERICS`` chooses:

- ``portable``: every library's code path is pinned to the x86-64 baseline one
  (:data:`PORTABLE_ENV`), which every x86-64 CPU runs the same way, so a run's numbers are
  the same on any x86-64 machine with FMA (:func:`cpu_has_fma`: glibc's libm is not pinned);
  it costs about 1.8-1.9 times the CPU time of native;
- ``native`` (the default, since portable costs more than 25%): each library picks its
  fastest path for this CPU; the numbers are the same on every machine of the same CPU
  family, not across families.

:func:`apply` sets the variables and is called by ``pegexplore/__init__`` before anything
imports numpy or torch: they are read when those libraries load (numpy, OpenBLAS) or first
dispatch (ATen, MKL, oneDNN). A process that imported numpy or torch before ``pegexplore``
cannot be pinned any more: a warning says so, and each run's provenance records what was in
effect (:func:`provenance`, written into ``config.json`` by
:mod:`pegexplore.rundir`, outside the config hash). Measurements, the cost and what
"identical" means: ``docs/reproducibility.md``.
"""

from __future__ import annotations

import os
import platform
import sys
import warnings
from collections.abc import MutableMapping
from pathlib import Path
from typing import Any

from .config import ConfigError  # the standard library only: numpy and torch are not loaded

__all__ = ["DEFAULT_MODE", "KNOBS", "MODES", "MODE_ENV", "PORTABLE_ENV", "NumericsError",
           "apply", "check", "cpu_has_fma", "cpu_model", "in_effect", "mode", "provenance"]

MODE_ENV = "PEGEXPLORE_NUMERICS"
"""The environment variable that picks the mode."""
MODES = ("portable", "native")
"""The modes (module docstring)."""
DEFAULT_MODE = "native"
"""The mode when ``PEGEXPLORE_NUMERICS`` is unset: portable would be the default if it cost at
most 25% more than native; measured, it costs 89% more CPU time (docs/reproducibility.md)."""

PORTABLE_ENV: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "default",  # ATen's elementwise/reduction kernels: no AVX2/AVX-512
    "MKL_CBWR": "COMPATIBLE",  # MKL's BLAS (torch's mm/bmm): its CPU-independent code path
    "ONEDNN_MAX_CPU_ISA": "SSE41",  # oneDNN's JIT kernels capped at SSE4.1
    # numpy's runtime SIMD dispatch (numpy 2.4's targets above the X86_V2 baseline it needs)
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Nehalem",  # numpy's/scipy's OpenBLAS: the SSE4.2 kernels
}
"""The variables portable mode sets, and their values."""
KNOBS = (*PORTABLE_ENV, "MKL_ENABLE_INSTRUCTIONS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
         "OPENBLAS_NUM_THREADS", "GLIBC_TUNABLES")
"""Variables that change which kernels run; the ones set are recorded in the provenance."""

_LATE = "imported before pegexplore"
_PROBLEMS: list[str] = []  # what apply() found wrong; check() raises the first


class NumericsError(ConfigError):
    """A bad ``PEGEXPLORE_NUMERICS`` or an environment that contradicts portable mode."""


def mode(environ: MutableMapping[str, str] | None = None) -> str:
    """The requested mode (``PEGEXPLORE_NUMERICS``, else :data:`DEFAULT_MODE`)."""
    env = os.environ if environ is None else environ
    return env.get(MODE_ENV, "").strip().lower() or DEFAULT_MODE


def _conflicts(env: MutableMapping[str, str]) -> list[str]:
    return [f"{k}={env[k]}" for k, v in PORTABLE_ENV.items()
            if k in env and env[k].strip().lower() != v.lower()]


def apply(environ: MutableMapping[str, str] | None = None,
          loaded: set[str] | None = None) -> list[str]:
    """Set portable mode's variables in ``environ`` (default ``os.environ``) when it is the
    mode; return the problems found (also kept for :func:`check`, and warned about once).

    A variable the environment already sets to another value is a contradiction (portable
    mode's numbers would not be portable): it is left as it is and reported. ``loaded``: the
    modules already imported (default ``sys.modules``); numpy or torch among them means the
    variables come too late for them in this process.
    """
    env = os.environ if environ is None else environ
    problems: list[str] = []
    m = mode(env)
    if m not in MODES:
        problems.append(f"{MODE_ENV}={env.get(MODE_ENV)!r} is invalid: use one of "
                        f"{', '.join(MODES)}")
    elif m == "portable":
        bad = _conflicts(env)
        if bad:
            problems.append(f"{MODE_ENV}=portable pins " + ", ".join(
                f"{k.split('=')[0]}={PORTABLE_ENV[k.split('=')[0]]}" for k in bad)
                + f" but the environment sets {', '.join(bad)}: unset it, or set "
                f"{MODE_ENV}=native")
        unset = [k for k in PORTABLE_ENV if k not in env]  # set before: inherited, in effect
        for k, v in PORTABLE_ENV.items():
            env.setdefault(k, v)
        early = sorted({"numpy", "torch"} & set(sys.modules if loaded is None else loaded))
        if early and unset:
            problems.append(f"{' and '.join(early)} {_LATE}, so "
                            f"{MODE_ENV}=portable cannot pin its kernels in this process: "
                            "import pegexplore first (runs record what was in effect)")
    if environ is None:
        _PROBLEMS[:] = problems
        for p in problems:  # the contradictions stop the first run (check) instead
            if _LATE in p:
                warnings.warn(f"pegexplore: {p}", RuntimeWarning, stacklevel=3)
    return problems


def check() -> None:
    """Raise :class:`NumericsError` (one line) if the mode is invalid or contradicted by the
    environment; runs call it before they start (a run that only came too late to pin its
    kernels is not stopped: its provenance says so)."""
    hard = [p for p in _PROBLEMS if _LATE not in p]
    if hard:
        raise NumericsError(hard[0])


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else what :mod:`platform` knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def cpu_has_fma() -> bool | None:
    """Whether the CPU has FMA (``/proc/cpuinfo``; None where unknown). glibc's libm, which
    ATen's default kernels call, takes its FMA variants on such CPUs when the process starts
    (before any Python runs): portable numbers are the same on every x86-64 CPU with FMA."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("flags"):
                return "fma" in line.split(":", 1)[1].split()
    except OSError:
        pass
    return None


def _numpy_dispatch() -> list[str]:
    """numpy's dispatched SIMD targets that are in use in this process."""
    import numpy as np

    features = np._core._multiarray_umath.__cpu_features__  # type: ignore[attr-defined]
    dispatch = getattr(np._core._multiarray_umath, "__cpu_dispatch__", [])  # type: ignore
    return [f for f in dispatch if features.get(f)]


def in_effect() -> list[str]:
    """What in this process differs from portable mode's pins (empty: portable holds)."""
    import torch

    out = []
    cap = torch.backends.cpu.get_cpu_capability()
    if cap != PORTABLE_ENV["ATEN_CPU_CAPABILITY"].upper():
        out.append(f"ATen uses {cap} kernels")
    simd = _numpy_dispatch()
    if simd:
        out.append(f"numpy dispatches {' '.join(simd)}")
    out += [f"{k}={os.environ.get(k)}" for k, v in PORTABLE_ENV.items()
            if os.environ.get(k, "").lower() != v.lower()]
    if cpu_has_fma() is False:
        out.append("the CPU has no FMA: glibc's libm takes its other variants")
    return out


def provenance() -> dict[str, Any]:
    """How this process computes floats: the mode, the variables in :data:`KNOBS` that are
    set, torch's CPU capability, numpy's SIMD targets in use, torch's threads, the CPU model,
    and (portable mode) whether the pins hold here (``portable_in_effect``)."""
    import torch

    out: dict[str, Any] = {
        "numerics": mode(),
        "env": {k: os.environ[k] for k in KNOBS if k in os.environ},
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy_simd": _numpy_dispatch(),
        "torch_threads": torch.get_num_threads(),
        "cpu_model": cpu_model(),
        "cpu_fma": cpu_has_fma(),
        "machine": platform.machine(),
    }
    if out["numerics"] == "portable":
        missing = in_effect()
        out["portable_in_effect"] = not missing
        if missing:
            out["portable_missing"] = missing
    return out
