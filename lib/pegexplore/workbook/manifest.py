"""``figures/manifest.json``: which notebook, profile, config hashes and seeds made each
figure, and the provenance of its runs (git commit and wall time), kept across redraws."""

from __future__ import annotations

import json
import time
from typing import Any

import pandas as pd

from ..io import atomic_write_json, atomic_write_text, exclusive
from ..paths import Paths
from ..rundir import git_commit

__all__ = ["PROVENANCE", "record_figure"]

PROVENANCE = ("commit", "notebook_wall_s")
"""Fields of a manifest entry that say when and by which commit its runs were made: kept as
they are while the rest of the entry (notebook, profile, config hashes, seeds, the runs'
measured wall time) stays the same, so a redraw does not overwrite them."""


def record_figure(paths: Paths, profile: str, started: float, stem: str, notebook: str,
                  runs: pd.DataFrame | None) -> None:
    """Add or update ``stem``'s entry of ``paths.figures / "manifest.json"``.

    The entry's :data:`PROVENANCE` (commit, notebook wall time since ``started``, a
    ``time.perf_counter()`` value) is the runs': it is kept while the rest of the entry is
    unchanged (a redraw from the same tables), and set anew when the runs changed (other
    config hashes or seeds, other measured wall times). The file is written only when its
    content changes; the redraw's own commit and time go to ``build/<profile>/redraws.json``
    (not committed).
    """
    with exclusive(paths.build / "manifest.lock"):  # notebooks run side by side
        _record(paths, profile, started, stem, notebook, runs)


def _record(paths: Paths, profile: str, started: float, stem: str, notebook: str,
            runs: pd.DataFrame | None) -> None:
    path = paths.figures / "manifest.json"
    old_text = path.read_text() if path.is_file() else ""
    manifest = json.loads(old_text) if old_text else {}
    entry: dict[str, Any] = {
        "notebook": f"notebooks/{notebook}.ipynb", "profile": profile,
    }
    if runs is not None and "hash" in runs:
        entry["config_hashes"] = sorted(set(map(str, runs["hash"])))
        entry["seeds"] = sorted({int(s) for s in runs["seed"]}) if "seed" in runs else []
        if "wall_s" in runs:  # compute time of the runs themselves (cached or not)
            entry["runs_wall_s"] = round(float(runs["wall_s"].sum()), 1)
    now = {"commit": git_commit(),
           "notebook_wall_s": round(time.perf_counter() - started, 1)}
    old = manifest.get(stem, {})
    same = {k: v for k, v in old.items() if k not in PROVENANCE} == entry and \
        all(k in old for k in PROVENANCE)
    entry.update({k: old[k] for k in PROVENANCE} if same else now)
    manifest[stem] = entry
    text = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    if text != old_text:
        atomic_write_text(path, text)
    log = paths.build / "redraws.json"
    redraws = json.loads(log.read_text()) if log.is_file() else {}
    redraws[stem] = {**now, "notebook": entry["notebook"], "runs_provenance_kept": same,
                     "at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    atomic_write_json(log, redraws)
