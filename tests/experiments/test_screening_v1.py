"""The screening study on the calibrated v1 tasks: its sweeps are v0's on v1, v0's are
unchanged, an unknown version is refused, and the smoke profile's v1 screening runs end to end
into its own table, selection, report and figures."""

from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from pegexplore.cli.main import main
from pegexplore.errors import UserError
from pegexplore.experiments.screening import (
    run_screening,
    screening_specs,
    screening_stem,
    select_configs,
    write_selection,
)
from pegexplore.paths import ROOT, for_profile
from pegexplore.workbook.profiles import load_profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand


def _digest(hashes: list[str]) -> str:
    return hashlib.sha256(" ".join(sorted(hashes)).encode()).hexdigest()[:16]


def _wb(profile: str, root: Path) -> Workbook:
    return Workbook(load_profile(profile), for_profile(profile, root))


def test_the_v1_sweeps_are_the_v0_grid_on_the_v1_tasks(tmp_path: Path) -> None:
    wb = _wb("default", tmp_path)
    v0, v1 = screening_specs(wb), screening_specs(wb, "v1")
    assert [s.name for s in v1] == ["screenv1-A-ours", "screenv1-A-ucb-greedy", "screenv1-A-qnet"]
    for a, b in zip(v0, v1, strict=True):
        assert (a.grid, a.seeds) == (b.grid, b.seeds)
        assert "env_version" not in a.base and b.base["env_version"] == "v1"
    configs = [c for s in v1 for c in expand(s)]
    assert len(configs) == 90 and {c.env_version for c in configs} == {"v1"}
    assert {c.seed for c in configs} == {100, 101, 102, 103, 104}
    assert {c.episodes for c in configs} == {100} and {c.task for c in configs} == {"A"}
    assert {(c.learner.lr, c.learner.batch_size, c.learner.update_impl) for c in configs} == \
        {(1e-3, 2, "fused")}
    assert {c.learner_preset for c in configs} == {"literal"}  # no selection file matters
    assert {c.hash() for c in configs}.isdisjoint({c.hash() for s in v0 for c in expand(s)})


def test_the_v1_base_is_applied_under_the_screening_protocol(tmp_path: Path) -> None:
    import dataclasses

    wb = _wb("smoke", tmp_path)
    wb = dataclasses.replace(wb, profile=dataclasses.replace(
        wb.profile, v1_base={"learner.update_impl": "fused", "planner_max_evals": 7,
                             "learner.lr": 5e-4}))
    (cfg, _) = [c for s in screening_specs(wb, "v1") for c in expand(s)]
    assert cfg.planner_max_evals == 7 and cfg.learner.update_impl == "fused"
    assert cfg.learner.lr == 1e-3  # the screening's base is the protocol: it wins


def test_the_v0_screening_keeps_its_names_and_hashes(tmp_path: Path) -> None:
    """Pinned before the v1 screening existed; the default's are the committed table's."""
    for profile, names, digest in (
            ("default", ["screen-A-ours", "screen-A-ucb-greedy", "screen-A-qnet"],
             "f860717a58305305"),
            ("smoke", ["screen-A-ours"], "f05bc19cce82fe13")):
        specs = screening_specs(_wb(profile, tmp_path))
        assert [s.name for s in specs] == names
        assert _digest([c.hash() for s in specs for c in expand(s)]) == digest
    committed = pd.read_csv(ROOT / "data" / "screening_runs.csv", usecols=["hash"], dtype=str)
    assert _digest(list(committed["hash"])) == "f860717a58305305"


def test_an_unknown_version_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert [screening_stem(v) for v in ("v0", "v1")] == ["screening", "screening_v1"]
    with pytest.raises(UserError, match="'v2' is invalid: must be one of v0, v1"):
        screening_specs(_wb("smoke", tmp_path), "v2")
    assert main(["screen", "--env-version", "v2", "--set", "profile=smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pegexplore screen: error: --env-version 'v2' is invalid: must be one of "
                   "v0, v1"]
    assert not (for_profile("smoke").data / "screening_v2_runs.csv").exists()


def test_smoke_screening_on_v1_end_to_end(tmp_path: Path) -> None:
    """The v1 table, selection file, report and figures beside v0's, which stay absent."""
    from pegexplore.experiments.redraw import redraw
    from pegexplore.report import write_health_results
    from pegexplore.report.index_md import figure_index

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    runs = run_screening(wb, "v1")
    data = wb.paths.data
    assert len(runs) == 2 and (data / "screening_v1_runs.csv").is_file()
    assert set(runs["sweep"]) == {"screenv1-A-ours"} and sorted(runs["changes"]) == [0, 1]
    assert runs["health_ucb_range"].notna().all()
    assert not (data / "screening_runs.csv").exists()
    sel = select_configs(wb.read_table("screening_v1_runs"))
    assert list(sel["method"]) == ["ours"]
    path = write_selection(wb, runs, "v1")
    assert path == data / "screening_v1_selected.toml"
    prov = tomllib.loads(path.read_text())["provenance"]
    assert prov["env_version"] == "v1" and prov["runs"] == 2
    assert prov["table"].endswith("screening_v1_runs.csv") and prov["table_sha256"]
    block = write_health_results(wb, "v1")
    assert block is not None and "screening_v1_runs.csv" in block
    assert (data / "screening_v1.md").read_text().startswith(
        "# Learner health: the screening's tables on the v1 tasks (smoke profile)")
    assert write_health_results(wb) is None and not (data / "screening.md").exists()
    index = figure_index(wb)
    assert "(`learner_health`, notebook" in index  # not drawn yet
    assert "learner_health_v1" not in index  # on demand: not listed until drawn
    drawn = redraw(wb, tour=False)
    assert {"learner_health_v1", "screening_v1"} <= set(drawn)
    assert not {"learner_health", "screening"} & set(drawn)
    assert drawn["screening_v1"].axes[0].get_title().startswith("Screening on v1:")
