"""The notebooks' handle on the workbook: profile, folders, cached sweeps, figures, manifest.

A notebook opens a :class:`Workbook` for its profile, asks it to run sweeps (cached by config
hash in ``data/runs/``) and to summarise them into compact tables (``data/*.csv``), and saves
figures through it, which records each one in ``manifest.json`` (notebook, profile, config
hashes, seeds, and the provenance of the runs: git commit and wall time). A table is reused
without any run when it already holds exactly the runs the profile asks for (same config
hashes), so a fresh clone redraws every figure from the committed tables in seconds; such a
redraw leaves ``manifest.json`` as it was (the redraw's own commit and time go to
``build/<profile>/redraws.json``, not committed). A committed table is validated when it is
read (:func:`~pegexplore.workbook.tables.read_csv_table`): a damaged one stops with an error
naming its file and line, instead of being taken for missing runs; and before any sweep
starts, the number of runs and their estimated core-seconds are printed.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..config import ConfigError
from ..io import atomic_write_bytes, atomic_write_text
from ..paths import Paths, for_profile
from ..rundir import is_complete, run_dir
from .manifest import record_figure
from .profiles import Profile, load_profile
from .sweep import SweepConfig, run_sweeps
from .sweep_spec import SweepSpec, expand
from .tables import TableError, read_csv_table, where

__all__ = ["SavedFigure", "Workbook", "gif_bytes"]


class SavedFigure(list):
    """The paths :meth:`Workbook.save_figure` wrote; shown in a notebook as the saved PNG."""

    def __repr__(self) -> str:
        return "saved " + ", ".join(where(Path(p)) for p in self)

    def _repr_png_(self) -> bytes | None:
        png = [p for p in self if Path(p).suffix == ".png"]
        return Path(png[0]).read_bytes() if png else None


def gif_bytes(frames: Sequence[Any], fps: int = 8) -> bytes:
    """RGB frames as an animated GIF (Pillow; the same frames give the same bytes)."""
    import io

    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
    return buf.getvalue()


def _stack(fresh: pd.DataFrame, known: pd.DataFrame) -> pd.DataFrame:
    """``fresh`` rows (summarised from run directories) above ``known`` ones (from tables);
    either may be empty. An empty side is left out of the concatenation, which would
    otherwise turn the other side's integer columns into floats (a reused row's ``100``
    written back as ``100.0``)."""
    parts = [df for df in (fresh, known) if len(df)]
    return pd.concat(parts, ignore_index=True) if parts else fresh


@dataclasses.dataclass
class Workbook:
    """One notebook's session: its profile, folders and sweep settings."""

    profile: Profile
    """The experiment scale (``lib/pegexplore/workbook/profiles/<name>.toml``)."""
    paths: Paths
    """Folders for figures, tables, runs and scratch output."""
    workers: int = 2
    """Parallel runs (joblib processes) for local sweeps."""
    ray_address: str = ""
    """Ray cluster address; empty = local processes."""
    started: float = dataclasses.field(default_factory=time.perf_counter)
    """When the notebook opened the workbook (for the manifest's wall time)."""
    progress: bool = True
    """Show tqdm bars over runs."""

    @classmethod
    def open(cls, profile: str, workers: int = 2, ray_address: str = "",
             root: Path | None = None) -> Workbook:
        """The workbook for ``profile`` (validated: an unknown profile or a bad parameter
        fails here, before any run)."""
        if not isinstance(profile, str):
            raise ConfigError(f"profile={profile!r} has the wrong type: expected a string")
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise ConfigError(f"workers={workers!r} is invalid: must be an integer >= 1")
        if not isinstance(ray_address, str):
            raise ConfigError(f"ray_address={ray_address!r} has the wrong type: expected a "
                              "string")
        prof = load_profile(profile)
        return cls(prof, for_profile(profile, root).ensure(), workers, ray_address)

    def __repr__(self) -> str:
        p = self.profile
        return (f"Workbook(profile={p.name!r}, seeds={len(p.seeds)}, tasks={p.tasks}, "
                f"figures={self.paths.figures}, tables={self.paths.data}, "
                f"runs={self.paths.runs}, backend="
                f"{'ray ' + self.ray_address if self.ray_address else f'{self.workers} workers'})")

    def _repr_markdown_(self) -> str:
        """One sentence for a notebook (it wraps between words, as a long repr does not)."""
        p = self.profile
        backend = (f"the Ray cluster at `{self.ray_address}`" if self.ray_address
                   else f"{self.workers} worker processes")
        return (f"**Workbook**, profile `{p.name}`: {len(p.seeds)} seeds, tasks "
                f"{', '.join(p.tasks)}; figures in `{where(self.paths.figures)}/`, tables in "
                f"`{where(self.paths.data)}/`, cached runs in `{where(self.paths.runs)}/`; "
                f"missing runs would run on {backend}.")

    # ---- sweeps and cached tables ------------------------------------------------------------
    def sweep_options(self) -> SweepConfig:
        """How the sweeps of this notebook run (joblib locally, or the Ray cluster)."""
        if self.ray_address:
            return SweepConfig(workers=self.workers, backend="ray", address=self.ray_address,
                               progress=self.progress)
        return SweepConfig(workers=self.workers, progress=self.progress)

    def run(self, specs: Sequence[SweepSpec], skip: Collection[str] = ()) -> list[Path]:
        """Run every incomplete run of ``specs`` (one pool for all of them) except those
        whose config hash is in ``skip``; their run directories, in order.

        A failed run fails the notebook (after the others finished), naming it. Before any
        run starts, the number of runs to do and their estimated core-seconds are printed
        (:meth:`estimate`).
        """
        todo: dict[str, tuple[str, Any]] = {}
        for spec in specs:
            for c in expand(spec):
                h = c.hash()
                if h not in skip and not is_complete(run_dir(self.paths.runs, spec.kind, c)):
                    todo.setdefault(h, (spec.name, c))
        if todo:
            print(self.estimate(todo), file=sys.stderr, flush=True)
        paths: list[Path] = []
        results = run_sweeps(specs, self.paths.runs, self.sweep_options(), skip=skip)
        for spec, res in zip(specs, results, strict=True):
            if res.failures:
                f = res.failures[0]
                raise RuntimeError(f"{len(res.failures)} run(s) of sweep {spec.name} failed; "
                                   f"first: {f['error']} (config {json.dumps(f['config'])})")
            paths.extend(res.runs)
        return paths

    def estimate(self, todo: dict[str, tuple[str, Any]]) -> str:
        """One line: how many runs ``todo`` (config hash -> (sweep name, config)) holds and
        their core-seconds, estimated from the measured ``wall_s`` of the tables in this
        profile's ``data/``: a run's own row if a table has it, else the mean of the rows of
        its sweep."""
        by_hash: dict[str, float] = {}
        by_sweep: dict[str, list[float]] = {}
        sources: set[str] = set()
        for path in sorted(self.paths.data.glob("*.csv")):
            with path.open(encoding="utf-8") as f:
                header = next(csv.reader([f.readline()]), [])
            if not {"hash", "wall_s"} <= set(header):
                continue
            try:
                df = read_csv_table(path)
            except TableError:
                continue
            for h, w, sw in zip(df["hash"], df["wall_s"],
                                df["sweep"] if "sweep" in df else [None] * len(df), strict=True):
                if isinstance(w, int | float) and math.isfinite(w):
                    by_hash[str(h)] = float(w)
                    by_sweep.setdefault(str(sw), []).append(float(w))
                    sources.add(path.name)
        total, measured = 0.0, 0
        for h, (sweep, _) in todo.items():
            if h in by_hash:
                total, measured = total + by_hash[h], measured + 1
            elif by_sweep.get(sweep):
                total, measured = total + float(np.mean(by_sweep[sweep])), measured + 1
        n = len(todo)
        line = f"{self.profile.name}: {n} run(s) to do"
        if not measured:
            return line + " (no measured time of runs like them in the tables: cost unknown)"
        if measured < n:
            total *= n / measured  # the runs without a measured time cost the average
        workers = 1 if self.ray_address else self.workers
        hours = total / 3600 / min(workers, n)
        return (f"{line}, estimated {total:,.0f} core-seconds (about {hours:.1f} h on "
                f"{min(workers, n)} worker(s)), from measured times of {measured} of them in "
                f"{', '.join(sorted(sources))}")

    def table(self, name: str, specs: Sequence[SweepSpec],
              summarise: Callable[[list[Path]], pd.DataFrame],
              reuse: Sequence[str] = (),
              relabel: Callable[[pd.DataFrame], pd.DataFrame] | None = None,
              refresh: bool = False) -> pd.DataFrame:
        """The compact table ``data/<name>.csv`` of the runs of ``specs``.

        When every run directory is here, the table is summarised anew from them (cheap, and
        it picks up changes to the summary code). Otherwise, when the committed table holds
        exactly the expected config hashes (column ``hash``), it is reused as it is (a fresh
        clone redraws the figures without rerunning). Else only the runs with no row anywhere
        are run: rows are taken by config hash from ``data/<name>.partial.csv`` (finished runs
        an interrupted session saved with :meth:`save_partial`) and from the tables named in
        ``reuse`` (the same config run for another figure, e.g. Fig. 4's undisturbed condition
        in ``fig3_runs``), whose labels ``relabel`` rewrites for these specs. With ``refresh``,
        a complete committed table still has the rows of the run directories that are here
        summarised anew (the others kept as committed): how rows written by older summary
        code gain its new columns from the runs that were rerun.
        """
        path = self.paths.data / f"{name}.csv"
        pairs = [(spec.kind, c) for spec in specs for c in expand(spec)]
        order = list(dict.fromkeys(c.hash() for _, c in pairs))
        local = {c.hash() for kind, c in pairs if is_complete(run_dir(self.paths.runs, kind, c))}
        known = None
        if len(local) < len(order) and path.is_file():
            cached = read_csv_table(path)
            if "hash" in cached and set(cached["hash"]) == set(order):
                if not (refresh and local):
                    return cached
                known = cached[~cached["hash"].isin(local)]  # the local rows summarised anew
        if known is None:
            known = self._known_rows(name, set(order) - local, reuse, relabel)
        runs = self.run(specs, skip=set(known["hash"]))
        fresh = summarise([p for p in dict.fromkeys(runs) if is_complete(p)])
        df = _stack(fresh, known)
        missing = set(order) - set(df["hash"])
        if missing:
            raise RuntimeError(f"{name}: {len(missing)} expected run(s) missing from the summary")
        df = df.set_index("hash", drop=False).loc[order].reset_index(drop=True)
        self.write_table(name, df)
        self._partial_path(name).unlink(missing_ok=True)
        return df

    def save_partial(self, name: str, specs: Sequence[SweepSpec],
                     summarise: Callable[[list[Path]], pd.DataFrame],
                     reuse: Sequence[str] = (),
                     relabel: Callable[[pd.DataFrame], pd.DataFrame] | None = None
                     ) -> Path | None:
        """Save the rows of the finished runs of ``specs`` (with those saved earlier, and
        those of the ``reuse`` tables, as :meth:`table` takes them) into
        ``data/<name>.partial.csv``, so that another machine, without this one's run
        directories, runs only the rest; None when nothing is finished."""
        pairs = [(spec.kind, c) for spec in specs for c in expand(spec)]
        paths = list(dict.fromkeys(run_dir(self.paths.runs, k, c) for k, c in pairs))
        done = [p for p in paths if is_complete(p)]
        fresh = summarise(done) if done else pd.DataFrame({"hash": []})
        hashes = {c.hash() for _, c in pairs} - set(fresh["hash"])
        known = self._known_rows(name, hashes, reuse, relabel)
        df = _stack(fresh, known)
        if not len(df):
            return None
        return self.write_table(f"{name}.partial", df)

    def _partial_path(self, name: str) -> Path:
        return self.paths.data / f"{name}.partial.csv"

    def _known_rows(self, name: str, hashes: set[str], reuse: Sequence[str],
                    relabel: Callable[[pd.DataFrame], pd.DataFrame] | None) -> pd.DataFrame:
        """Rows for ``hashes`` from ``<name>.partial.csv`` and then the ``reuse`` tables."""
        if reuse and relabel is None:
            raise ValueError("rows reused from other tables need a relabel function")
        parts = []
        sources = [(self._partial_path(name), None)] + \
            [(self.paths.data / f"{t}.csv", relabel) for t in reuse]
        for src, fix in sources:
            if not hashes or not src.is_file():
                continue
            rows = read_csv_table(src)
            rows = rows[rows["hash"].isin(hashes)].drop_duplicates("hash")
            if len(rows):
                parts.append(fix(rows) if fix else rows)
                hashes = hashes - set(rows["hash"])
        return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame({"hash": []})

    def write_table(self, name: str, df: pd.DataFrame) -> Path:
        """Write ``data/<name>.csv`` atomically."""
        path = self.paths.data / f"{name}.csv"
        atomic_write_text(path, df.to_csv(index=False, lineterminator="\n"))
        return path

    def read_table(self, name: str) -> pd.DataFrame:
        """``data/<name>.csv`` (written by an earlier notebook); a clear error if missing."""
        path = self.paths.data / f"{name}.csv"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing: run the notebook that writes {name} "
                                    "first (make figures runs them in order)")
        return read_csv_table(path)

    def fig3_runs(self) -> pd.DataFrame:
        """Fig. 3's per-run table (written by 01_ablation)."""
        return self.read_table("fig3_runs")

    # ---- outputs -----------------------------------------------------------------------------
    def save_figure(self, fig: Any, stem: str, notebook: str,
                    runs: pd.DataFrame | None = None) -> SavedFigure:
        """Save ``fig`` as ``figures/<stem>.png`` and ``.pdf``, record it in the manifest and
        close it; the returned paths display as the saved PNG in a notebook (so a cell that
        ends with this call shows the figure once, with any matplotlib backend)."""
        import matplotlib.pyplot as plt

        from ..plotting import savefig_atomic

        paths = savefig_atomic(fig, self.paths.figures / stem)
        plt.close(fig)
        self.record(stem, notebook, runs)
        return SavedFigure(paths)

    def save_gif(self, frames: Sequence[Any], stem: str, notebook: str, fps: int = 8) -> Path:
        """Save RGB frames as ``figures/<stem>.gif`` (Pillow) and record it."""
        path = self.paths.figures / f"{stem}.gif"
        atomic_write_bytes(path, gif_bytes(frames, fps))
        self.record(stem, notebook, None)
        return path

    def record(self, stem: str, notebook: str, runs: pd.DataFrame | None) -> None:
        """Add or update ``stem``'s entry of ``figures/manifest.json``
        (:func:`~pegexplore.workbook.manifest.record_figure`)."""
        record_figure(self.paths, self.profile.name, self.started, stem, notebook, runs)

    def write_text(self, name: str, text: str) -> Path:
        """Write ``figures/<name>`` atomically."""
        path = self.paths.figures / name
        atomic_write_text(path, text)
        return path
