"""The figure index (:mod:`pegexplore.report.index_md`): the manifest's provenance lines
and the index of a fresh and of a full registry."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from pegexplore.report.index_md import figure_index, manifest_seeds_text, provenance_lines
from pegexplore.workbook import figures
from pegexplore.workbook.session import Workbook


@pytest.mark.parametrize(("seeds", "text"), [
    ([], ""), ([3], "seeds 3"), ([0, 1], "seeds 0, 1"), ([3, 4, 5], "seeds 3-5"),
    ([0, 2, 3], "seeds 0, 2, 3")])
def test_seeds_text_of_the_manifest(seeds: list[int], text: str) -> None:
    """``_seeds_text``: empty for no seeds, a range only for 3 or more contiguous ones."""
    assert manifest_seeds_text(seeds) == text


def test_provenance_lines() -> None:
    """The manifest's record as index lines: nothing recorded, no sweep, no commit."""
    assert provenance_lines(None) == ["- provenance: not recorded in `manifest.json`"]
    assert provenance_lines({"config_hashes": []}) == \
        ["- provenance: no commit recorded (no sweep behind it)"]
    assert provenance_lines({"commit": "0123456789abcdef+dirty"}) == \
        ["- provenance: recorded by commit `0123456789ab+dirty` (no sweep behind it)"]
    assert provenance_lines({"config_hashes": ["h1", "h2"], "commit": ""}) == [
        "- runs: 2 runs", "", "  <details><summary>config hashes (run directories "
        "<code>data/runs/&lt;kind&gt;-&lt;hash&gt;/</code>)</summary>", "", "  `h1` `h2`", "",
        "  </details>"]
    assert provenance_lines({"config_hashes": ["h1"], "commit": "abc"})[0] == \
        "- runs: 1 run; recorded by commit `abc`"
    assert provenance_lines({"config_hashes": ["h1"], "seeds": [0, 1, 2],
                               "runs_wall_s": 12345.6})[0] == \
        "- runs: 1 run, seeds 0-2, 12,346 core-seconds of runs"


def test_figure_index_without_a_manifest(tmp_path: Path) -> None:
    """No figure drawn and no manifest: every figure of the profile under "Not drawn yet",
    with its notebook, the text ending with a newline."""
    md = figure_index(Workbook.open("smoke", root=tmp_path))
    lines = md.split("\n")
    start = lines.index("## Not drawn yet")
    assert lines[start + 1] == ""
    assert lines[start + 2] == "- The three tasks (`tour_tasks`, notebook `00_tour`)"
    assert "bench_ddpg" not in md  # drawn for the default profile only
    assert md.endswith("\n- The pre-registered screening study (`screening`, notebook "
                       "`06_learner_health`)\n")


def test_figure_index_walks_the_whole_registry(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """A figure another profile draws does not stop the index; a file name with a dot in its
    stem is linked by its extension; a missing figure names its notebook."""
    fig = figures.FIGURES[0]
    other = dataclasses.replace(fig, stem="other", profiles=("default",))
    dotted = dataclasses.replace(fig, stem="tour.v2", title="Dotted")
    missing = dataclasses.replace(fig, stem="later", title="Later")
    monkeypatch.setattr(figures, "FIGURES", (other, dotted, missing))
    wb = Workbook.open("smoke", root=tmp_path)
    for f in dotted.files():
        (wb.paths.figures / f).write_bytes(b"x")
    md = figure_index(wb)
    assert "- files: [png](tour.v2.png) · [pdf](tour.v2.pdf)" in md
    assert f"- Later (`later`, notebook `{fig.notebook}`)" in md
    assert "other" not in md
