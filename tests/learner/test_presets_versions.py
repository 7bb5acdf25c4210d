"""The selection per simulator version (:mod:`pegexplore.learner.presets`): v1 runs the v0
selection until the screening on v1 wrote ``selected_v1.toml``, then that one; the v1 Fig. 3
rows made under the v0 selection keep their config hashes."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.experiments.screening import write_selection
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.learner import presets
from pegexplore.paths import for_profile
from pegexplore.workbook.profiles import load_profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand

V0 = {"advantage_output": "neg_softplus", "tau": 0.01}
V1 = {"advantage_output": "neg_softplus", "tau": 0.05, "value_target": "greedy"}
COMMITTED = Path(presets.__file__).parents[1] / "selected.toml"


def _write(path: Path, overrides: dict[str, dict]) -> Path:
    entries = {m: {"selection": "healthy", "overrides": o} for m, o in overrides.items()}
    return presets.write_selection_file({"table": "planted"}, entries, path)


@pytest.fixture
def files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """The library's two files, in ``tmp_path`` (v1's absent), and no override variable."""
    v0, v1 = _write(tmp_path / "selected.toml", {"ours": V0}), tmp_path / "selected_v1.toml"
    monkeypatch.setattr(presets, "SELECTION_FILE", v0)
    monkeypatch.setattr(presets, "SELECTION_V1_FILE", v1)
    monkeypatch.delenv(presets.SELECTION_ENV, raising=False)
    monkeypatch.delenv(presets.SELECTION_V1_ENV, raising=False)
    return v0, v1


def _learner(version: str) -> tuple[str, float, str]:
    cfg = ExplorationConfig(method="ours", env_version=version)  # type: ignore[arg-type]
    return cfg.learner.advantage_output, cfg.learner.tau, cfg.learner.value_target


def test_v1_runs_the_v0_selection_until_its_own_exists(files) -> None:
    v0, v1 = files
    assert presets.selection_path("v1") == v0 and _learner("v1") == _learner("v0")
    assert _learner("v1") == ("neg_softplus", 0.01, "behaviour")
    _write(v1, {"ours": V1, "qnet": {"tau": 0.01}})
    assert presets.selection_path("v1") == v1 and presets.selection_path("v0") == v0
    assert _learner("v1") == ("neg_softplus", 0.05, "greedy")
    assert _learner("v0") == ("neg_softplus", 0.01, "behaviour")  # v0 keeps its own
    assert presets.selected_overrides("qnet", "v1") == {"tau": 0.01}
    assert presets.selected_overrides("qnet") == {} and presets.selection_label("qnet") == ""
    assert presets.selection_label("qnet", "v1") == "healthy"
    assert ex.common._has_selection("qnet", "v1") and not ex.common._has_selection("qnet")
    v1.unlink()
    assert _learner("v1") == _learner("v0")


def test_the_environment_overrides_every_version_unless_v1_is_named(files, tmp_path,
                                                                    monkeypatch) -> None:
    _, v1 = files
    _write(v1, {"ours": V1})
    other = _write(tmp_path / "other.toml", {"ours": {"tau": 0.02}})
    monkeypatch.setenv(presets.SELECTION_ENV, str(other))
    assert presets.selection_path("v0") == presets.selection_path("v1") == other
    assert _learner("v1")[1] == 0.02
    own = _write(tmp_path / "own_v1.toml", {"ours": {"tau": 0.03}})
    monkeypatch.setenv(presets.SELECTION_V1_ENV, str(own))
    assert presets.selection_path("v1") == own and _learner("v1")[1] == 0.03
    assert _learner("v0")[1] == 0.02
    monkeypatch.setenv(presets.SELECTION_V1_ENV, str(tmp_path / "absent.toml"))
    assert presets.selection_path("v1") == other  # no such file: the v0 selection


def test_a_sweep_worker_sees_the_v1_selection(files) -> None:
    """Workers rebuild each config from its dict: the same files give the same learner."""
    from pegexplore.config import from_mapping

    _, v1 = files
    _write(v1, {"ours": V1})
    cfg = ExplorationConfig(method="ours", env_version="v1")
    rebuilt = from_mapping(ExplorationConfig, cfg.to_dict())
    assert rebuilt.learner_preset == "selected" and rebuilt.hash() == cfg.hash()
    explicit = ExplorationConfig(method="ours", env_version="v1", learner=V1,
                                 learner_preset="literal")
    assert explicit.hash() == cfg.hash()


def _fig3_v1_selected(tmp_path: Path) -> dict[str, str]:
    wb = Workbook(load_profile("default"), for_profile("default", tmp_path))
    wb = dataclasses.replace(wb, profile=dataclasses.replace(wb.profile, v1_figures=["fig3"]))
    return {s.name: hashlib.sha256(" ".join(sorted(c.hash() for c in expand(s))).encode())
            .hexdigest()[:16] for s in ex.fig3_specs(wb, "v1") if s.name.endswith("-selected")}


TODAY = {"fig3v1-A-ours-selected": "bb70d6bb631f4342",
         "fig3v1-B-ours-selected": "2452050205b5b6ae"}
"""The default profile's v1 Fig. 3 selected sweeps under the committed v0 selection, pinned
before the v1 selection file existed (the runs a sweep made with them keep their hashes)."""


def test_the_v1_selected_rows_keep_their_hashes_without_a_v1_file(files, tmp_path,
                                                                  monkeypatch) -> None:
    _, v1 = files
    monkeypatch.setattr(presets, "SELECTION_FILE", COMMITTED)
    assert _fig3_v1_selected(tmp_path) == TODAY
    # a v1 selection equal to v0's reruns nothing; one that differs gives other configs
    committed = presets.load_selection(COMMITTED)["methods"]
    _write(v1, {m: e["overrides"] for m, e in committed.items()})
    assert _fig3_v1_selected(tmp_path) == TODAY
    _write(v1, {"ours": {**committed["ours"]["overrides"], "tau": 0.05}})
    changed = _fig3_v1_selected(tmp_path)
    assert set(changed) == set(TODAY) and not set(changed.values()) & set(TODAY.values())


def test_write_selection_on_v1_writes_the_v1_file(files, tmp_path, monkeypatch) -> None:
    from pegexplore import io
    from pegexplore.learner.config import LearnerConfig

    v0, v1 = files
    before = v0.read_bytes()
    wb = Workbook.open("default", root=tmp_path)  # the default profile: the library's file
    rows = [{"task": "A", "method": "ours", "seed": s, "successes": n,
             "point": json.dumps({"learner.advantage_output": adv}), "changes": c,
             "health_dead_heads": 0, "health_ucb_range": 1.0, "health_novelty_ratio": 2.0}
            for s in (100, 101) for adv, n, c in (("neg_relu", 1, 0), ("neg_softplus", 3, 1))]
    runs = pd.DataFrame(rows)
    wb.write_table("screening_v1_runs", runs)
    assert write_selection(wb, runs, "v1") == v1
    assert v0.read_bytes() == before  # v0's selection untouched
    data = presets.load_selection(v1)
    assert data["provenance"]["env_version"] == "v1"
    assert data["provenance"]["table"].endswith("data/screening_v1_runs.csv")
    assert v1.read_text().startswith("# The selected learner settings of each method on the "
                                     "v1 tasks")
    assert data["methods"]["ours"]["overrides"] == {
        "advantage_output": "neg_softplus", "batch_size": 2, "update_impl": "fused"}
    learner, preset = presets.resolve_preset("ours", LearnerConfig(), "selected", version="v1")
    assert preset == "selected" and learner.update_impl == "fused" and learner.tau == 0.05
    v0_learner = presets.resolve_preset("ours", LearnerConfig(), "selected")[0]
    assert v0_learner.tau == 0.01 and v0_learner.update_impl != "fused"  # v0's own

    # atomic: a write that fails before its rename leaves the old file whole, no temp file
    written = v1.read_bytes()

    def fail(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(io.os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_selection(wb, runs.assign(successes=runs.successes[::-1].to_numpy()), "v1")
    assert v1.read_bytes() == written
    assert [p.name for p in v1.parent.iterdir() if p.name.endswith(".tmp")] == []


def _default_v1(tmp_path: Path) -> Workbook:
    wb = Workbook(load_profile("default"), for_profile("default", tmp_path))
    return dataclasses.replace(wb, profile=dataclasses.replace(wb.profile, v1_figures=["fig3"]))


def test_the_v0_selection_rows_move_to_their_own_table_once_v1_selects_another(
        files, tmp_path, monkeypatch) -> None:
    _, v1 = files
    monkeypatch.setattr(presets, "SELECTION_FILE", COMMITTED)
    wb = _default_v1(tmp_path)
    assert ex.v0_selection_specs(wb) == [] and ex.run_fig3_v0_selection(wb).empty
    before = {s.name: s for s in ex.fig3_specs(wb, "v1")}["fig3v1-A-ours-selected"]
    old = [c.hash() for c in expand(before)]
    committed = presets.load_selection(COMMITTED)["methods"]
    _write(v1, {m: e["overrides"] for m, e in committed.items()})
    assert ex.v0_selection_specs(wb) == []  # the same selection: its rows stay where they are
    _write(v1, {"ours": {**committed["ours"]["overrides"], "tau": 0.05}})
    specs = ex.v0_selection_specs(wb)
    assert [s.name for s in specs] == ["fig3v1-A-ours-v0selection"]  # the screening's task
    assert [c.hash() for c in expand(specs[0])] == old  # the runs already made, in order
    assert not set(old) & {c.hash() for s in ex.fig3_specs(wb, "v1") for c in expand(s)}

    # the rows saved in the v1 partial under the -selected sweep: taken, relabelled, no run
    rows = pd.DataFrame({"hash": old, "sweep": before.name, "point": "{}", "task": "A",
                         "method": "ours", "seed": list(range(len(old))), "successes": 1,
                         "learner_preset": "selected"})
    wb.write_table("fig3_v1_runs.partial", rows)

    def run(specs, skip=()):
        assert not {c.hash() for s in specs for c in expand(s)} - set(skip), "nothing runs"
        return []

    monkeypatch.setattr(wb, "run", run)
    saved = ex.save_partial_tables(wb)  # before the v1 partial drops the rows
    assert ex.V0_SELECTION_TABLE in saved
    tables = ex.partial_tables(wb)  # only the v0-selection table takes rows of another
    assert {n for n, t in tables.items() if t.reuse} == {ex.V0_SELECTION_TABLE}
    (wb.paths.data / "fig3_v1_runs.partial.csv").unlink()
    table = ex.run_fig3_v0_selection(wb)  # from its own partial now
    assert list(table.hash) == old
    assert set(table.sweep) == {"fig3v1-A-ours-v0selection"}
    assert set(table.learner_preset) == {"selected"} and set(table.selection) == {"v0"}
    assert json.loads(table.point.iloc[0]) == {"learner.lr": 3e-4}
    assert (wb.paths.data / f"{ex.V0_SELECTION_TABLE}.csv").is_file()
