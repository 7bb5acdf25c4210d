"""``pegexplore verify`` on a tiny committed table of the smoke profile: it reruns the fixed
sample, reports identical runs as identical, tells a consistent rerun from one outside the
committed seeds' range, and exits non-zero only for the latter."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator

import pandas as pd
import pytest

from pegexplore import paths
from pegexplore.cli.main import main
from pegexplore.experiments import fig3_specs
from pegexplore.experiments.common import summarise_runs
from pegexplore.experiments.verify import sample
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import SweepSpec, expand

ROWS = [("fig3-A-random", 0), ("fig3-A-random", 1), ("fig3-A-ours", 0)]
"""(sweep, seed) of the tiny table's rows, in its order."""


@pytest.fixture(scope="module")
def committed(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, pd.DataFrame]:
    """A smoke workbook under a temporary root whose ``fig3_runs.csv`` holds the rows of
    :data:`ROWS`, made by real runs whose directories are then deleted (a fresh clone)."""
    root = tmp_path_factory.mktemp("root")
    wb = Workbook.open("smoke", workers=1, root=root)
    wb.progress = False
    specs = {s.name: s for s in fig3_specs(wb)}
    configs = [next(c for c in expand(specs[name]) if c.seed == seed) for name, seed in ROWS]
    one = []
    for cfg in configs:
        base = cfg.to_dict()
        seed = base.pop("seed")
        one.append(SweepSpec(name="tiny", kind="explore", base=base, grid={}, seeds=[seed]))
    runs = wb.run(one)
    table = summarise_runs(list(specs.values()))(runs)
    wb.write_table("fig3_runs", table)
    shutil.rmtree(wb.paths.runs)
    return root, table


def _verify(root, monkeypatch, capsys, *args: str) -> tuple[int, list[str]]:
    monkeypatch.setattr(paths, "ROOT", root)
    status = main(["verify", "--set", "profile=smoke", *args])
    return status, capsys.readouterr().out.strip().splitlines()


def test_the_sample_is_one_run_per_figure_and_method_in_table_order(committed) -> None:
    root, _ = committed
    wb = Workbook.open("smoke", root=root)
    chosen = sample(wb)
    assert [(s.spec.name, s.config.seed) for s in chosen] == [("fig3-A-random", 0),
                                                             ("fig3-A-ours", 0)]
    assert [s.config.hash() for s in sample(wb, 1)] == [chosen[0].config.hash()]


def test_verify_runs_2_reports_two_identical_runs(committed, monkeypatch, capsys) -> None:
    root, table = committed
    status, lines = _verify(root, monkeypatch, capsys, "--runs", "2")
    assert status == 0
    assert lines[0].startswith("verify smoke: 2 run(s) to do, estimated ")
    assert "from measured times of 2 of them in fig3_runs.csv" in lines[0]
    assert [ln.rsplit(": ", 1)[1] for ln in lines[1:3]] == ["identical", "identical"]
    assert table["hash"].iloc[0] in lines[1] and table["hash"].iloc[2] in lines[2]
    assert lines[3] == "verify smoke: 2 run(s), 0 outside their configuration's seed range"


@contextlib.contextmanager
def _doctored(root, **cells: object) -> Iterator[None]:
    """Change ``cells`` of the committed random rows (both seeds of that configuration), and
    restore the table afterwards."""
    path = root / "build" / "smoke" / "data" / "fig3_runs.csv"
    text = path.read_text()
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    rows = df["method"] == "random"
    for k, v in cells.items():
        df.loc[rows, k] = str(v)
    path.write_text(df.to_csv(index=False, lineterminator="\n"))
    try:
        yield
    finally:
        path.write_text(text)


def test_a_rerun_outside_the_committed_seed_range_exits_non_zero(committed, monkeypatch,
                                                                 capsys) -> None:
    root, table = committed
    episodes = int(table["episodes"].iloc[0])
    with _doctored(root, successes=episodes + 1):  # more successes than episodes: impossible
        status, lines = _verify(root, monkeypatch, capsys, "--runs", "1")
    assert status == 1
    assert "differs in successes" in lines[1]
    assert f"OUTSIDE the committed range [{episodes + 1}, {episodes + 1}] of 2 seed(s)" in lines[1]
    assert lines[2] == "verify smoke: 1 run(s), 1 outside their configuration's seed range"


def test_a_rerun_that_differs_inside_the_range_is_consistent(committed, monkeypatch,
                                                             capsys) -> None:
    root, table = committed
    random = table[table["method"] == "random"]
    with _doctored(root, steps=int(random["steps"].iloc[0]) + 1):
        status, lines = _verify(root, monkeypatch, capsys, "--runs", "1")
    assert status == 0
    lo, hi = random["successes"].min(), random["successes"].max()
    assert "differs in steps" in lines[1]
    assert f": consistent with the committed range [{lo}, {hi}] of 2 seed(s)" in lines[1]


@pytest.mark.parametrize("args", [["--runs", "0"], ["--set", "profile=huge"]])
def test_bad_arguments_are_one_line_errors(args, committed, monkeypatch, capsys) -> None:
    monkeypatch.setattr(paths, "ROOT", committed[0])
    assert main(["verify", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pegexplore verify: error:") and "\n" not in err


def test_the_v1_tables_are_sampled_after_the_v0_ones() -> None:
    """The quick profile's committed tables (v1 Fig. 3 beside v0): every v1 method is
    sampled once, after every v0 table's runs, from the v1 sweeps."""
    wb = Workbook.open("quick")
    if not (wb.paths.data / "fig3_v1_runs.csv").is_file():
        pytest.skip("the quick profile's v1 Fig. 3 table is not committed")
    chosen = sample(wb)
    tables = [s.table for s in chosen]
    first_v1 = tables.index("fig3_v1_runs")
    assert all(t.endswith("_v1") or t == "fig3_v1_runs" for t in tables[first_v1:])
    assert not any("v1" in t for t in tables[:first_v1])
    v1 = [s for s in chosen if s.table == "fig3_v1_runs"]
    assert {s.row["method"] for s in v1} == set(wb.read_table("fig3_v1_runs").method)
    assert all(s.spec.name.startswith("fig3v1-") for s in v1)
    assert all(s.config.env_version == "v1" for s in v1)
