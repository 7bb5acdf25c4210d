"""Run directories as bytes: packed where a run ran, landed atomically where the sweep is.

A sweep on a cluster runs each config in a scratch folder of its worker node; the finished
run directory (:mod:`pegexplore.rundir`: a few files, tens of KB for a smoke run, a few MB
for a full one) comes back to the driver as ``{relative path: bytes}`` and is written into
the driver's root by :func:`land_run`: every file into a hidden temporary folder beside the
target, the completion marker last, then one rename. The driver's folder is so the one
source of truth whatever the cluster's disks, and a driver killed while landing leaves no
half run (only a hidden ``.<name>.*.tmp`` folder, cleared the next time that run lands).

Some run kinds read other runs (DDPGfD and behaviour cloning read exploration runs, the
``demos`` field of their configs): :func:`pack_inputs` packs those directories on the driver,
:func:`unpack_inputs` lands them in the worker's scratch folder and points the config there,
and :func:`restore_inputs` writes the driver's paths back into the landed ``config.json``.
The config hash holds only the directories' names, so it is the same either way.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any

from ..io import atomic_write_bytes
from ..rundir import MARKER, is_complete

__all__ = ["RUN_INPUTS", "clear_landing", "land_run", "pack_inputs", "pack_run",
           "restore_inputs", "unpack_inputs"]

RUN_INPUTS: dict[str, str] = {"ddpg": "demos", "bc": "demos"}
"""Run kind -> the config field listing the run directories a run of that kind reads."""

Files = dict[str, bytes]
"""A packed run directory: POSIX path relative to the directory -> the file's bytes."""


def pack_run(path: str | Path) -> Files:
    """Every file under the run directory ``path``, by relative POSIX path (sorted)."""
    root = Path(path)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a run directory")
    return {f.relative_to(root).as_posix(): f.read_bytes()
            for f in sorted(root.rglob("*")) if f.is_file()}


def _relative(rel: str) -> PurePosixPath:
    p = PurePosixPath(rel)
    if p.is_absolute() or not p.parts or any(part in ("", ".", "..") for part in p.parts):
        raise ValueError(f"a packed run holds the path {rel!r}: expected a relative path "
                         "inside the run directory")
    return p


def _check_name(name: str) -> None:
    if not name or name.startswith(".") or "/" in name or os.sep in name:
        raise ValueError(f"{name!r} is not a run directory name (<kind>-<hash>)")


def clear_landing(root: str | Path, name: str) -> None:
    """Remove what a killed driver left while landing ``name`` in ``root``."""
    _check_name(name)
    for stale in Path(root).glob(f".{name}.*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)


def land_run(root: str | Path, name: str, files: Mapping[str, bytes]) -> Path:
    """Write the packed complete run ``files`` to ``root/name`` atomically and return it.

    Files go to a hidden temporary folder in ``root`` (each written atomically, the
    completion marker last), which is then renamed to ``root/name`` over an unfinished
    earlier attempt. A run already complete there is kept as it is (runs are idempotent by
    config hash: a second copy of the same run is not written).
    """
    _check_name(name)
    if MARKER not in files:
        raise ValueError(f"the packed run {name} has no {MARKER}: it is not a finished run")
    rels = {rel: _relative(rel) for rel in files}
    root = Path(root)
    target = root / name
    if is_complete(target):
        return target
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".tmp", dir=root))
    try:
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o777 & ~umask)  # the mode a plain mkdir gives, not mkdtemp's 0700
        for rel in sorted(files, key=lambda r: (r == MARKER, r)):  # the marker last
            atomic_write_bytes(tmp.joinpath(*rels[rel].parts), files[rel])
        if target.exists():  # an unfinished attempt (rundir.prepare clears those too)
            shutil.rmtree(target)
        os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    with contextlib.suppress(OSError):  # make the rename durable where the OS allows
        fd = os.open(root, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    return target


def pack_inputs(kind: str, cfg: Mapping[str, Any]) -> dict[str, Files]:
    """The run directories a ``kind`` run of config dict ``cfg`` reads, packed by name
    (those missing here are left out: the worker then reads the path as given)."""
    field = RUN_INPUTS.get(kind)
    if field is None:
        return {}
    return {Path(d).name: pack_run(d) for d in cfg.get(field, []) if Path(d).is_dir()}


def unpack_inputs(kind: str, cfg: Mapping[str, Any], inputs: Mapping[str, Files],
                  where: str | Path) -> dict[str, Any]:
    """Land ``inputs`` under ``where`` and return ``cfg`` with its input field pointing at
    them (entries not in ``inputs`` unchanged)."""
    out = dict(cfg)
    field = RUN_INPUTS.get(kind)
    if field is None or not inputs:
        return out
    out[field] = [str(land_run(where, Path(d).name, inputs[Path(d).name]))
                  if Path(d).name in inputs else d for d in cfg.get(field, [])]
    return out


def restore_inputs(kind: str, files: Files, cfg: Mapping[str, Any]) -> Files:
    """``files`` with the input field of ``config.json`` set back to ``cfg``'s (the
    driver's paths), written as :func:`pegexplore.io.atomic_write_json` writes it."""
    field = RUN_INPUTS.get(kind)
    if field is None or "config.json" not in files:
        return files
    stored = json.loads(files["config.json"])
    if stored["config"].get(field) == cfg.get(field):
        return files
    stored["config"][field] = cfg.get(field)
    text = json.dumps(stored, indent=2, sort_keys=True) + "\n"
    return {**files, "config.json": text.encode("utf-8")}
