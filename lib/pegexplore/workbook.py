"""The notebooks' handle on the workbook: profile, folders, cached sweeps, figures, manifest.

A notebook opens a :class:`Workbook` for its profile, asks it to run sweeps (cached by config
hash in ``data/runs/``) and to summarise them into compact tables (``data/*.csv``), and saves
figures through it, which records each one in ``manifest.json`` (notebook, profile, config
hashes, seeds, git commit, wall time). A table is reused without any run when it already holds
exactly the runs the profile asks for (same config hashes), so a fresh clone redraws every
figure from the committed tables in seconds.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from .config import ConfigError
from .io import atomic_write_bytes, atomic_write_json, atomic_write_text
from .paths import Paths, for_profile
from .profiles import Profile, load_profile
from .rundir import git_commit, is_complete, run_dir
from .sweep import SweepConfig, SweepSpec, expand, run_sweeps

__all__ = ["TEXT_COLUMNS", "Workbook"]

TEXT_COLUMNS = {c: str for c in ("hash", "point", "success", "eval_episode", "eval_success",
                                 "eval_success_rate", "eval_env_steps", "health_series")}
"""Columns of the compact tables that are strings (0/1 or number lists), never numbers."""


@dataclasses.dataclass
class Workbook:
    """One notebook's session: its profile, folders and sweep settings."""

    profile: Profile
    """The experiment scale (``lib/pegexplore/profiles/<name>.toml``)."""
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

        A failed run fails the notebook (after the others finished), naming it.
        """
        paths: list[Path] = []
        results = run_sweeps(specs, self.paths.runs, self.sweep_options(), skip=skip)
        for spec, res in zip(specs, results, strict=True):
            if res.failures:
                f = res.failures[0]
                raise RuntimeError(f"{len(res.failures)} run(s) of sweep {spec.name} failed; "
                                   f"first: {f['error']} (config {json.dumps(f['config'])})")
            paths.extend(res.runs)
        return paths

    def table(self, name: str, specs: Sequence[SweepSpec],
              summarise: Callable[[list[Path]], pd.DataFrame],
              reuse: Sequence[str] = (),
              relabel: Callable[[pd.DataFrame], pd.DataFrame] | None = None) -> pd.DataFrame:
        """The compact table ``data/<name>.csv`` of the runs of ``specs``.

        When every run directory is here, the table is summarised anew from them (cheap, and
        it picks up changes to the summary code). Otherwise, when the committed table holds
        exactly the expected config hashes (column ``hash``), it is reused as it is (a fresh
        clone redraws the figures without rerunning). Else only the runs with no row anywhere
        are run: rows are taken by config hash from ``data/<name>.partial.csv`` (finished runs
        an interrupted session saved with :meth:`save_partial`) and from the tables named in
        ``reuse`` (the same config run for another figure, e.g. Fig. 4's undisturbed condition
        in ``fig3_runs``), whose labels ``relabel`` rewrites for these specs.
        """
        path = self.paths.data / f"{name}.csv"
        pairs = [(spec.kind, c) for spec in specs for c in expand(spec)]
        order = list(dict.fromkeys(c.hash() for _, c in pairs))
        local = {c.hash() for kind, c in pairs if is_complete(run_dir(self.paths.runs, kind, c))}
        if len(local) < len(order) and path.is_file():
            cached = pd.read_csv(path, dtype=TEXT_COLUMNS)
            if "hash" in cached and set(cached["hash"]) == set(order):
                return cached
        known = self._known_rows(name, set(order) - local, reuse, relabel)
        runs = self.run(specs, skip=set(known["hash"]))
        fresh = summarise([p for p in dict.fromkeys(runs) if is_complete(p)])
        df = pd.concat([fresh, known], ignore_index=True) if len(known) else fresh
        missing = set(order) - set(df["hash"])
        if missing:
            raise RuntimeError(f"{name}: {len(missing)} expected run(s) missing from the summary")
        df = df.set_index("hash", drop=False).loc[order].reset_index(drop=True)
        self.write_table(name, df)
        self._partial_path(name).unlink(missing_ok=True)
        return df

    def save_partial(self, name: str, specs: Sequence[SweepSpec],
                     summarise: Callable[[list[Path]], pd.DataFrame]) -> Path | None:
        """Save the rows of the finished runs of ``specs`` (with those saved earlier) into
        ``data/<name>.partial.csv``, so that another machine, without this one's run
        directories, runs only the rest; None when nothing is finished."""
        pairs = [(spec.kind, c) for spec in specs for c in expand(spec)]
        paths = list(dict.fromkeys(run_dir(self.paths.runs, k, c) for k, c in pairs))
        done = [p for p in paths if is_complete(p)]
        fresh = summarise(done) if done else pd.DataFrame({"hash": []})
        hashes = {c.hash() for _, c in pairs} - set(fresh["hash"])
        known = self._known_rows(name, hashes, (), None)
        df = pd.concat([fresh, known], ignore_index=True) if len(known) else fresh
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
            rows = pd.read_csv(src, dtype=TEXT_COLUMNS)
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
        return pd.read_csv(path, dtype=TEXT_COLUMNS)

    def fig3_runs(self) -> pd.DataFrame:
        """Fig. 3's per-run table (written by 01_ablation)."""
        return self.read_table("fig3_runs")

    # ---- outputs -----------------------------------------------------------------------------
    def save_figure(self, fig: Any, stem: str, notebook: str,
                    runs: pd.DataFrame | None = None) -> list[Path]:
        """Save ``fig`` as ``figures/<stem>.png`` and ``.pdf`` and record it in the manifest."""
        from .plotting import savefig_atomic

        paths = savefig_atomic(fig, self.paths.figures / stem)
        self.record(stem, notebook, runs)
        return paths

    def save_gif(self, frames: Sequence[Any], stem: str, notebook: str, fps: int = 8) -> Path:
        """Save RGB frames as ``figures/<stem>.gif`` (Pillow) and record it."""
        import io

        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(1000 / fps), loop=0)
        path = self.paths.figures / f"{stem}.gif"
        atomic_write_bytes(path, buf.getvalue())
        self.record(stem, notebook, None)
        return path

    def record(self, stem: str, notebook: str, runs: pd.DataFrame | None) -> None:
        """Add or replace ``stem``'s entry of ``figures/manifest.json``."""
        path = self.paths.figures / "manifest.json"
        manifest = json.loads(path.read_text()) if path.is_file() else {}
        entry: dict[str, Any] = {
            "notebook": f"notebooks/{notebook}.ipynb", "profile": self.profile.name,
            "commit": git_commit(),
            "notebook_wall_s": round(time.perf_counter() - self.started, 1),
        }
        if runs is not None and "hash" in runs:
            entry["config_hashes"] = sorted(set(map(str, runs["hash"])))
            entry["seeds"] = sorted({int(s) for s in runs["seed"]}) if "seed" in runs else []
            if "wall_s" in runs:  # compute time of the runs themselves (cached or not)
                entry["runs_wall_s"] = round(float(runs["wall_s"].sum()), 1)
        manifest[stem] = entry
        atomic_write_json(path, manifest)

    def write_text(self, name: str, text: str) -> Path:
        """Write ``figures/<name>`` atomically."""
        path = self.paths.figures / name
        atomic_write_text(path, text)
        return path
