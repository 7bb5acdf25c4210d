"""Committed tables are validated when read, sweeps say what they cost, and a redraw keeps the
manifest (the runs' provenance) as it was."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.methods import CONTROLS
from pegexplore.paths import ROOT
from pegexplore.workbook import session as wbmod
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand
from pegexplore.workbook.tables import TableError, read_csv_table


class _NoRuns(Exception):
    pass


@pytest.fixture
def no_sweeps(monkeypatch):
    """Any sweep that would start fails the test at once (nothing is run)."""

    def refuse(*args, **kwargs):
        raise _NoRuns("a sweep started")

    monkeypatch.setattr(wbmod, "run_sweeps", refuse)


def _default_root(tmp_path):
    (tmp_path / "data").mkdir()
    return tmp_path


def test_truncated_fig3_table_is_an_error_naming_file_and_line(tmp_path, no_sweeps) -> None:
    root = _default_root(tmp_path)
    text = (ROOT / "data" / "fig3_runs.csv").read_text()
    cut = text[: len(text) - 40]  # an interrupted copy: the last row ends mid-line
    (root / "data" / "fig3_runs.csv").write_text(cut)
    wb = Workbook.open("default", workers=1, root=root)
    with pytest.raises(TableError) as e:
        ex.run_fig3(wb)
    msg = str(e.value)
    assert "\n" not in msg
    assert f"fig3_runs.csv line {cut.count(chr(10)) + 1}" in msg
    assert "git checkout -- " in msg and "fig3_runs.csv" in msg
    assert not list((root / "data" / "runs").iterdir())  # no run started


def _set_field(line: str, i: int, value: str) -> str:
    head = line.split(",", 7)  # the first seven columns hold no quoted commas
    head[i] = value
    return ",".join(head)


@pytest.mark.parametrize("damage, problem", [
    (lambda lines: [*lines[:5], lines[5].rsplit(",", 6)[0], *lines[6:]],
     "line 6: .* fields where the header has"),
    (lambda lines: [*lines[:3], _set_field(lines[3], 0, ""), *lines[4:]],
     "line 4: the config hash is empty"),
    (lambda lines: [*lines[:3], _set_field(lines[3], 6, "1 1"), *lines[4:]],
     "line 4: column 'successes' holds '1 1' where line 2"),
    (lambda lines: [*lines, lines[7]], "repeats line 8"),
    (lambda lines: [*lines[:2], _set_field(lines[2], 3, "x"), *lines[3:]],
     "line 3: column 'seed' holds 'x' where line 2"),
])
def test_damaged_rows_are_named(tmp_path, damage, problem) -> None:
    lines = (ROOT / "data" / "fig3_runs.csv").read_text().splitlines()
    path = tmp_path / "t.csv"
    path.write_text("\n".join(damage(lines)) + "\n")
    with pytest.raises(TableError, match=problem):
        read_csv_table(path)


def test_committed_tables_are_valid() -> None:
    for path in sorted((ROOT / "data").rglob("*.csv")):
        if "runs" not in path.relative_to(ROOT / "data").parts[:1]:
            read_csv_table(path)


def test_a_sweep_says_how_many_runs_and_their_core_seconds_first(tmp_path, no_sweeps,
                                                                 capsys) -> None:
    root = _default_root(tmp_path)
    full = read_csv_table(ROOT / "data" / "fig3_runs.csv")
    gone = full[full.method == "ours"].head(4)
    full.drop(gone.index).to_csv(root / "data" / "fig3_runs.csv", index=False,
                                 lineterminator="\n")  # a valid table missing four runs
    wb = Workbook.open("default", workers=2, root=root)
    with pytest.raises(_NoRuns):
        ex.run_fig3(wb)
    err = capsys.readouterr().err
    line = next(x for x in err.splitlines() if "run(s) to do" in x)
    # the table's own rows are reused: only the four missing runs are to do, and the runs of
    # the learner-free controls, which joined Fig. 3 after the table was committed
    specs = ex.fig3_specs(wb)
    controls = {cfg.hash() for spec in specs if spec.base.get("method") in CONTROLS
                for cfg in expand(spec)} - set(full["hash"])
    assert line.startswith(f"default: {len(gone) + len(controls)} run(s) to do")
    if not controls:  # the estimate is then from the four runs' measured times alone
        seconds = float(line.split("estimated ")[1].split(" core")[0].replace(",", ""))
        assert seconds == pytest.approx(gone["wall_s"].sum(), rel=0.5)
    assert "fig3_runs.csv" in line


def test_redraw_keeps_the_runs_provenance_and_the_file(tmp_path) -> None:
    wb = Workbook.open("quick", workers=1, root=tmp_path)
    runs = pd.DataFrame({"hash": ["aaaaaaaaaaaa", "bbbbbbbbbbbb"], "seed": [0, 1],
                         "wall_s": [100.0, 200.0]})
    manifest = wb.paths.figures / "manifest.json"
    wb.record("fig", "01_ablation", runs)
    first = json.loads(manifest.read_text())["fig"]
    assert first["runs_wall_s"] == 300.0 and first["config_hashes"] == list(runs.hash)
    first["commit"], first["notebook_wall_s"] = "runs-commit", 6628.9  # the session that ran
    manifest.write_text(json.dumps({"fig": first}, indent=2, sort_keys=True) + "\n")
    before = manifest.stat().st_mtime_ns, manifest.read_bytes()
    shutil.rmtree(wb.paths.build)
    Workbook.open("quick", workers=1, root=tmp_path).record("fig", "01_ablation", runs)
    assert (manifest.stat().st_mtime_ns, manifest.read_bytes()) == before  # not rewritten
    redraw = json.loads((wb.paths.build / "redraws.json").read_text())["fig"]
    assert redraw["runs_provenance_kept"] and redraw["commit"] != "runs-commit"
    rerun = runs.assign(wall_s=[90.0, 250.0])  # the runs were made again
    wb.record("fig", "01_ablation", rerun)
    entry = json.loads(manifest.read_text())["fig"]
    assert entry["commit"] != "runs-commit" and entry["notebook_wall_s"] != 6628.9


def test_saved_figure_displays_as_its_png(tmp_path) -> None:
    import matplotlib.pyplot as plt

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    saved = wb.save_figure(fig, "toy", notebook="00_tour")
    assert [p.name for p in saved] == ["toy.png", "toy.pdf"]
    assert saved._repr_png_() == (wb.paths.figures / "toy.png").read_bytes()
    assert repr(saved).startswith("saved ") and "PosixPath" not in repr(saved)
    assert not plt.fignum_exists(fig.number)  # closed: the inline backend does not show it again


def test_make_figures_shows_the_cost_lines_of_a_notebook() -> None:
    """`pegexplore notebook` passes the kernel's cost lines (not its progress bars) on to
    the terminal through papermill's stderr_file."""
    import io

    from pegexplore.workbook.notebook import CostLines

    out = io.StringIO()
    stream = CostLines(out)
    stream.write("explore A/ours:  10%|#  | 1/10\r")
    stream.write("default: 4 run(s) to do, estimated 455 core-seconds (about 0.1 h on 2 "
                 "worker(s))\nsweep fig3-A-ours: 20 runs, 16 already complete, 4 to run\n")
    assert out.getvalue().splitlines() == [
        "default: 4 run(s) to do, estimated 455 core-seconds (about 0.1 h on 2 worker(s))",
        "sweep fig3-A-ours: 20 runs, 16 already complete, 4 to run"]
