"""Run directories: one folder per run, named by its config hash, complete only when marked.

Every run kind (exploration, DDPG, ...) writes into ``ROOT/<kind>-<hash>/``: first
``config.json`` (the resolved config), then its results, each file atomically, and last the
completion marker ``complete.json`` (wall time, commit, versions). A directory without the
marker is an unfinished run: a sweep reruns it from scratch, so a killed run never counts.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
from pathlib import Path
from typing import Any

from . import numerics
from .config import Config
from .io import atomic_write_json

__all__ = ["MARKER", "git_commit", "is_complete", "mark_complete", "prepare", "read_config",
           "run_dir", "run_hash"]

MARKER = "complete.json"


def run_dir(root: str | Path, kind: str, cfg: Config) -> Path:
    """``root/<kind>-<config hash>`` (deterministic: no timestamps, so caching works)."""
    return Path(root) / f"{kind}-{cfg.hash()}"


def run_hash(path: str | Path) -> str:
    """The config hash of the run directory ``path`` (``<kind>-<hash>``, :func:`run_dir`)."""
    return Path(path).name.rsplit("-", 1)[-1]


def is_complete(path: str | Path) -> bool:
    """Whether the run in ``path`` finished (its completion marker exists)."""
    return (Path(path) / MARKER).is_file()


def prepare(path: str | Path, cfg: Config) -> Path:
    """Start a run in ``path``: clear leftovers of an unfinished attempt, write config.json:
    the resolved config, its hash and the numerics ``provenance`` (mode, the variables in
    effect, CPU capability and model: :func:`pegexplore.numerics.provenance`; not part of
    the hash). A bad numerics mode raises :class:`~pegexplore.numerics.NumericsError`
    before anything is written."""
    numerics.check()
    p = Path(path)
    if p.exists() and not is_complete(p):
        shutil.rmtree(p)
    p.mkdir(parents=True, exist_ok=True)
    atomic_write_json(p / "config.json", {"class": type(cfg).__name__, "hash": cfg.hash(),
                                           "config": cfg.to_dict(),
                                           "provenance": numerics.provenance()})
    return p


def mark_complete(path: str | Path, **meta: Any) -> None:
    """Write the completion marker with ``meta`` plus commit and versions."""
    info = {"commit": git_commit(), "python": platform.python_version(), **meta}
    atomic_write_json(Path(path) / MARKER, info)


def read_config(path: str | Path) -> dict[str, Any]:
    """The resolved config dict stored in a run directory."""
    return json.loads((Path(path) / "config.json").read_text())["config"]


GIT_STATUS = ("git", "-c", "filter.nbstripout.clean=cat", "-c", "filter.nbstripout.required=false",
              "status", "--porcelain", "--untracked-files=no")
"""How :func:`git_commit` asks whether the tree is dirty: with the notebooks' clean filter
turned off. The filter starts a Python process per notebook whose timestamp git has not
seen, so after a checkout, a copy or a ``touch`` the plain ``git status`` took over 10 s and
the commit was recorded as ``unknown`` (for every run and figure). Notebooks are kept
stripped in the tree (``make lab`` saves them so, papermill writes to ``build/``), so the
raw comparison gives the same answer; a notebook saved with outputs counts as a change."""


def git_commit(where: str | Path | None = None) -> str:
    """The git commit of ``where`` (default: the workbook's checkout) with ``+dirty`` if the
    tree has changes, or ``unknown``; a Ray worker runs a shipped copy outside git and gets
    the driver's in PEGEXPLORE_COMMIT."""
    if os.environ.get("PEGEXPLORE_COMMIT"):
        return os.environ["PEGEXPLORE_COMMIT"]
    here = Path(where) if where is not None else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(list(GIT_STATUS), cwd=here, capture_output=True, text=True,
                               check=True, timeout=10).stdout
        return sha + ("+dirty" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
