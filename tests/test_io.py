"""Atomic writers and run directories."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pegexplore import rundir
from pegexplore.config import Config
from pegexplore.io import atomic_open, atomic_savez, atomic_write_csv, atomic_write_json, load_npz


def test_failed_write_leaves_old_file_and_no_temp(tmp_path) -> None:
    p = tmp_path / "x.json"
    atomic_write_json(p, {"a": 1})
    with pytest.raises(RuntimeError), atomic_open(p) as f:
        f.write('{"half": ')
        raise RuntimeError("killed")
    assert p.read_text() == '{\n  "a": 1\n}\n'
    assert sorted(q.name for q in tmp_path.iterdir()) == ["x.json"]


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_written_files_get_the_mode_open_gives_under_the_umask(tmp_path, umask) -> None:
    """Not mkstemp's private 0600: a figure rewritten by a notebook stays readable."""
    import os
    import stat

    old = os.umask(umask)
    try:
        (tmp_path / "plain").write_text("x")  # what open() gives, the reference
        atomic_write_json(tmp_path / "a.json", {"a": 1})
        atomic_write_json(tmp_path / "a.json", {"a": 2})  # replacing keeps it too
        atomic_savez(tmp_path / "b.npz", x=np.arange(2))
    finally:
        os.umask(old)
    expected = stat.S_IMODE((tmp_path / "plain").stat().st_mode)
    assert expected == 0o666 & ~umask
    for name in ("a.json", "b.npz"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == expected, name


def test_npz_and_csv_round_trip(tmp_path) -> None:
    atomic_savez(tmp_path / "a.npz", x=np.arange(3), y=np.ones((2, 2), np.float32))
    d = load_npz(tmp_path / "a.npz")
    assert d["x"].tolist() == [0, 1, 2] and d["y"].dtype == np.float32
    atomic_write_csv(tmp_path / "a.csv", [{"a": 1, "b": True, "c": 0.1}, {"a": 2, "b": False}])
    assert (tmp_path / "a.csv").read_text() == "a,b,c\n1,1,0.1\n2,0,\n"


@dataclasses.dataclass(frozen=True)
class _Cfg(Config):
    seed: int = 0
    """Seed."""


def test_run_dir_protocol(tmp_path) -> None:
    cfg = _Cfg(seed=3)
    d = rundir.run_dir(tmp_path, "toy", cfg)
    assert d.name == f"toy-{cfg.hash()}"
    rundir.prepare(d, cfg)
    (d / "partial.csv").write_text("x")
    assert not rundir.is_complete(d)
    rundir.prepare(d, cfg)  # an unfinished attempt is cleared
    assert not (d / "partial.csv").exists()
    assert rundir.read_config(d) == {"seed": 3}
    rundir.mark_complete(d, wall_s=1.0)
    assert rundir.is_complete(d)


def _bump(path: str, lock: str, n: int) -> None:
    from pegexplore.io import atomic_write_text, exclusive

    for _ in range(n):
        with exclusive(lock):
            p = Path(path)
            count = int(p.read_text()) if p.is_file() else 0
            atomic_write_text(p, str(count + 1))


def test_exclusive_serialises_read_modify_writes_across_processes(tmp_path) -> None:
    """Two processes that read, increment and rewrite one file under the lock lose no update
    (what the manifest relies on when `make -j` runs notebooks side by side)."""
    import multiprocessing as mp

    path, lock = str(tmp_path / "count.txt"), str(tmp_path / "count.lock")
    ctx = mp.get_context("fork")
    procs = [ctx.Process(target=_bump, args=(path, lock, 150)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    assert Path(path).read_text() == "300"
