"""The figure index (``figures/README.md``, ``figures/<profile>/README.md``): every figure of a
profile with its caption, notebook, tables and the runs behind it, from the figure registry."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ..workbook.session import Workbook
from .formatting import plural

INDEX_NAME = "README.md"
"""The figure index's file name in each profile's figures folder."""

THUMB_WIDTH = 360
"""Thumbnail width in the index, in pixels."""


def _link(target: Path, start: Path, text: str) -> str:
    """A markdown link from the folder ``start`` to ``target`` (relative, POSIX)."""
    return f"[{text}]({Path(os.path.relpath(target, start)).as_posix()})"


def manifest_seeds_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds)) if seeds else ""


def provenance_lines(entry: dict[str, Any] | None) -> list[str]:
    """The manifest's record of a figure as index lines: commit, runs, their config hashes."""
    if not entry:
        return ["- provenance: not recorded in `manifest.json`"]
    hashes = list(entry.get("config_hashes", []))
    c = str(entry.get("commit", ""))
    commit = f"recorded by commit `{c[:12]}{'+dirty' if c.endswith('+dirty') else ''}`" \
        if c else ""
    if not hashes:
        return [f"- provenance: {commit or 'no commit recorded'} (no sweep behind it)"]
    parts = [plural(len(hashes), "run")]
    if entry.get("seeds"):
        parts.append(manifest_seeds_text(list(entry["seeds"])))
    if entry.get("runs_wall_s") is not None:
        parts.append(f"{float(entry['runs_wall_s']):,.0f} core-seconds of runs")
    lines = ["- runs: " + ", ".join(parts) + (f"; {commit}" if commit else "")]
    if hashes:
        lines += ["", "  <details><summary>config hashes (run directories "
                  "<code>data/runs/&lt;kind&gt;-&lt;hash&gt;/</code>)</summary>", "",
                  "  " + " ".join(f"`{h}`" for h in hashes), "", "  </details>"]
    return lines


def figure_index(wb: Workbook) -> str:
    """The figure index of ``wb``'s profile as markdown (see :func:`write_figure_index`)."""
    from ..paths import ROOT
    from ..workbook.figures import FIGURES, claims_line

    figs, data = wb.paths.figures, wb.paths.data
    manifest_path = figs / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    name = wb.profile.name
    verdicts = figs / "replication_report.md"
    verdicts_ref = _link(verdicts, figs, verdicts.name) if verdicts.is_file() else \
        f"`{verdicts.name}` (not written yet)"
    out = [f"# Figures ({name} profile)", "",
           "Every figure of this folder: what to look at, which claims it judges, the notebook "
           "that draws it, the tables it is drawn from and the runs behind it (config hashes "
           "from `manifest.json`). Written by `notebooks/05_replication_report.ipynb` "
           "(`pegexplore.report.write_figure_index`) from the figure registry "
           f"`lib/pegexplore/workbook/figures.py`; the verdicts are in {verdicts_ref}. "
           f"Executed notebooks, as HTML: `build/{name}/html/` after `make figures"
           f"{'' if name == 'default' else ' PROFILE=' + name}`.", ""]
    missing = []
    for fig in FIGURES:
        if not fig.drawn_for(name):
            continue
        thumb = figs / fig.files()[0]
        if not thumb.is_file():
            if not fig.v1_figure or fig.v1_figure in wb.profile.v1_figures:
                missing.append(fig)
            continue
        rel = thumb.name
        files = " · ".join(_link(figs / f, figs, f.rsplit(".", 1)[1]) for f in fig.files()
                           if (figs / f).is_file())
        out += [f"## {fig.title}", "",
                f'<a href="{rel}"><img src="{rel}" width="{THUMB_WIDTH}" alt="{fig.stem}"></a>',
                "", f"{fig.caption}  ", claims_line(fig), ""]
        if fig.notebook:
            nb = ROOT / "notebooks" / f"{fig.notebook}.ipynb"
            out.append(f"- notebook: {_link(nb, figs, f'notebooks/{fig.notebook}.ipynb')} "
                       f"(`{fig.plot}`)")
        else:
            out.append(f"- drawn by `{fig.made_by}` (`{fig.plot}`)")
        tables = [(_link(data / t, figs, t) if (data / t).is_file() else f"`{t}` (not written "
                   "yet)") for t in fig.tables]
        out.append("- tables: " + (", ".join(tables) if tables else "none (drawn from a fresh "
                                   "run, not from a table)"))
        out.append(f"- files: {files}")
        if fig.notebook:
            out += provenance_lines(manifest.get(fig.stem))
        out.append("")
    if missing:
        out += ["## Not drawn yet", ""] + \
            [f"- {f.title} (`{f.stem}`, notebook `{f.notebook or f.made_by}`)" for f in missing]
        out.append("")
    return "\n".join(out)


def write_figure_index(wb: Workbook) -> Path:
    """Write ``figures/README.md`` (``figures/<profile>/README.md``): every figure of the
    profile as a thumbnail link with its two-line caption (what to look at; which claims it
    judges), its notebook, its tables and its runs' config hashes from the manifest, so a
    reader goes from a picture to the runs behind it. Deterministic: the same figures,
    tables and manifest give the same bytes."""
    return wb.write_text(INDEX_NAME, figure_index(wb))
