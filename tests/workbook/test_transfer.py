"""Run directories packed on a worker and landed on the driver (pegexplore.workbook.transfer),
and a run executed as a Ray worker executes it (pegexplore.workbook.cluster.run_on_worker),
without a cluster."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from pegexplore.config import Config, config_hash
from pegexplore.io import atomic_write_json
from pegexplore.rundir import MARKER, is_complete, mark_complete, prepare, run_dir
from pegexplore.workbook import cluster, jobs, transfer


def make_run(root: Path, name: str = "fake-0123456789ab") -> Path:
    d = root / name
    d.mkdir(parents=True)
    (d / "config.json").write_text('{"config": {}}\n')
    (d / "sub").mkdir()
    (d / "sub" / "data.bin").write_bytes(bytes(range(256)))
    (d / MARKER).write_text("{}\n")
    return d


def test_a_packed_run_lands_with_the_same_files(tmp_path: Path) -> None:
    run = make_run(tmp_path / "worker")
    files = transfer.pack_run(run)
    assert sorted(files) == ["complete.json", "config.json", "sub/data.bin"]
    landed = transfer.land_run(tmp_path / "driver", run.name, files)
    assert landed == tmp_path / "driver" / run.name and is_complete(landed)
    assert transfer.pack_run(landed) == files
    assert [p.name for p in (tmp_path / "driver").iterdir()] == [run.name]  # no temp left


def test_landing_writes_the_marker_last_and_a_failure_leaves_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    files = transfer.pack_run(make_run(tmp_path / "worker"))
    written: list[str] = []
    real = transfer.atomic_write_bytes

    def record(path: Path, data: bytes) -> None:
        written.append(Path(path).name)
        real(path, data)

    monkeypatch.setattr(transfer, "atomic_write_bytes", record)
    transfer.land_run(tmp_path / "a", "fake-0123456789ab", files)
    assert written[-1] == MARKER and sorted(written) == sorted(Path(f).name for f in files)

    def fail_on_marker(path: Path, data: bytes) -> None:
        if Path(path).name == MARKER:
            raise OSError("disk full")
        real(path, data)

    monkeypatch.setattr(transfer, "atomic_write_bytes", fail_on_marker)
    with pytest.raises(OSError, match="disk full"):
        transfer.land_run(tmp_path / "b", "fake-0123456789ab", files)
    assert list((tmp_path / "b").iterdir()) == []


def test_landing_replaces_an_unfinished_attempt_and_keeps_a_complete_run(tmp_path: Path) -> None:
    files = transfer.pack_run(make_run(tmp_path / "worker"))
    unfinished = tmp_path / "driver" / "fake-0123456789ab"
    unfinished.mkdir(parents=True)
    (unfinished / "config.json").write_text("stale")
    (unfinished / "leftover.csv").write_text("x")
    transfer.land_run(tmp_path / "driver", unfinished.name, files)
    assert transfer.pack_run(unfinished) == files
    other = {**files, "config.json": b"another copy"}
    transfer.land_run(tmp_path / "driver", unfinished.name, other)  # a duplicate result
    assert transfer.pack_run(unfinished) == files


@pytest.mark.parametrize(("name", "files", "message"), [
    ("fake-1", {"config.json": b""}, "no complete.json"),
    ("fake-1", {MARKER: b"", "../escape": b""}, "relative path"),
    ("fake-1", {MARKER: b"", "/etc/x": b""}, "relative path"),
    ("../fake-1", {MARKER: b""}, "not a run directory name"),
    (".fake-1", {MARKER: b""}, "not a run directory name"),
])
def test_bad_packed_runs_are_refused_before_anything_is_written(
        tmp_path: Path, name: str, files: dict[str, bytes], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        transfer.land_run(tmp_path / "driver", name, files)
    assert not (tmp_path / "driver").exists() or list((tmp_path / "driver").iterdir()) == []


def test_clear_landing_removes_only_that_runs_leftovers(tmp_path: Path) -> None:
    for n in (".fake-1.abc.tmp", ".fake-2.abc.tmp", "fake-1"):
        (tmp_path / n).mkdir()
    transfer.clear_landing(tmp_path, "fake-1")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".fake-2.abc.tmp", "fake-1"]


# -- a run kind that reads other runs (as DDPGfD and behaviour cloning read exploration runs)


@dataclasses.dataclass(frozen=True)
class ReaderConfig(Config):
    """Sums the values of the runs it reads."""

    seed: int = 0
    """Seed."""
    demos: list[str] = dataclasses.field(default_factory=list)
    """Run directories read."""

    def hash(self) -> str:  # as DDPGConfig's: the directories' names only
        return config_hash(self.replace(demos=[Path(d).name for d in self.demos]))


def run_in(root: Path, cfg: ReaderConfig) -> Path:
    path = run_dir(root, "reader", cfg)
    prepare(path, cfg)
    total = sum(json.loads((Path(d) / "value.json").read_text()) for d in cfg.demos)
    atomic_write_json(path / "total.json", total + cfg.seed)
    mark_complete(path)
    return path


def test_a_run_executed_as_on_a_worker_lands_as_a_local_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(transfer.RUN_INPUTS, "reader", "demos")
    driver = tmp_path / "driver"
    demos = []
    for i, v in enumerate((2, 5)):
        d = driver / f"explore-00000000000{i}"
        d.mkdir(parents=True)
        atomic_write_json(d / "value.json", v)
        mark_complete(d)
        demos.append(str(d))
    cfg = ReaderConfig(seed=1, demos=demos)
    target = (__name__, "ReaderConfig", "run_in")
    local = jobs.run_one("reader", target, cfg.to_dict(), str(tmp_path / "local"), 1)
    assert local["ok"], local
    res = cluster.run_on_worker("reader", target, cfg.to_dict(), 1, cluster.installed_versions(),
                                transfer.pack_inputs("reader", cfg.to_dict()))
    assert res["ok"], res
    assert not Path(res["path"]).exists()  # the worker's scratch folder is gone
    files = transfer.restore_inputs("reader", res["files"], cfg.to_dict())
    landed = transfer.land_run(driver, Path(local["path"]).name, files)
    assert json.loads((landed / "total.json").read_text()) == 8
    ours, theirs = transfer.pack_run(landed), transfer.pack_run(local["path"])
    assert ours.pop(MARKER) and theirs.pop(MARKER)  # wall time, commit: provenance
    assert ours == theirs  # config.json names the driver's demo paths, byte for byte


def test_a_worker_with_other_versions_runs_nothing(tmp_path: Path) -> None:
    expected = {**cluster.installed_versions(), "torch": "0.0.1"}
    res = cluster.run_on_worker("reader", (__name__, "ReaderConfig", "run_in"),
                                ReaderConfig().to_dict(), 1, expected, {})
    assert res["ok"] is False and "the driver has 0.0.1" in res["fatal"]
    assert "files" not in res
