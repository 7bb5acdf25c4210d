"""``pegexplore notebook``: run one workbook notebook headless with papermill.

What ``make figures`` calls for each notebook. Before any cell runs, the parameters are validated
(:class:`NotebookConfig`; an unknown profile or a parameter of the wrong type fails here, so no
run starts). A failing cell fails the command with the notebook and the cell named on one line;
a cell that exceeds ``timeout_s`` is reported the same way (papermill does not mark it).
The executed notebook goes to a build folder that is not committed
(``build/<profile>/notebooks/``), and an HTML copy of it to ``build/<profile>/html/`` so the
results can be browsed without starting Jupyter.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

from .cli import Command, UserError
from .config import Config, require
from .profiles import PROFILE_NAMES, load_profile

KERNEL = "pegexplore"
"""The Jupyter kernel ``make setup`` registers for the workbook's venv."""


@dataclasses.dataclass(frozen=True)
class NotebookConfig(Config):
    """How ``pegexplore notebook NOTEBOOK`` runs a notebook."""

    profile: str = "default"
    """Experiment scale: smoke, quick, default or paper (``lib/pegexplore/profiles/*.toml``)."""
    out: str = ""
    """Executed notebook path; empty = ``build/<profile>/notebooks/<name>.ipynb``."""
    timeout_s: int = 4 * 3600
    """Per-cell execution timeout in seconds (a timed-out cell fails the run, named)."""
    workers: int = 2
    """Parallel worker processes for the notebook's sweeps."""
    ray_address: str = ""
    """Run the sweeps on this Ray cluster instead of local processes (``paper`` profile)."""
    kernel: str = KERNEL
    """Jupyter kernel name."""

    def check(self) -> None:
        require(self.profile in PROFILE_NAMES, "profile", "one of " + ", ".join(PROFILE_NAMES),
                self.profile)
        require(self.timeout_s > 0, "timeout_s", "a positive number of seconds", self.timeout_s)
        require(self.workers >= 1, "workers", "an integer >= 1", self.workers)


def execute(notebook: str | Path, cfg: NotebookConfig) -> Path:
    """Execute ``notebook`` with papermill; raise :class:`UserError` naming a failing cell."""
    import papermill as pm
    from nbclient.exceptions import CellTimeoutError
    from papermill.exceptions import PapermillExecutionError

    nb = Path(notebook).resolve()
    if not nb.is_file():
        raise UserError(f"notebook {notebook} does not exist")
    load_profile(cfg.profile)  # fail before any cell runs
    root = nb.parent.parent
    out = Path(cfg.out) if cfg.out else root / "build" / cfg.profile / "notebooks" / nb.name
    out.parent.mkdir(parents=True, exist_ok=True)
    params = {"profile": cfg.profile, "workers": cfg.workers, "ray_address": cfg.ray_address}
    t0 = time.perf_counter()
    env_before = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "Agg"
    try:
        pm.execute_notebook(
            str(nb), str(out), parameters=params, kernel_name=cfg.kernel, cwd=str(nb.parent),
            progress_bar=sys.stderr.isatty(), execution_timeout=cfg.timeout_s,
        )
    except PapermillExecutionError as e:
        raise UserError(
            f"{nb.name} failed in cell {e.exec_count} ({_first_line(e.source)}): "
            f"{e.ename}: {_first_line(e.evalue)} [executed copy: {out}]"
        ) from None
    except CellTimeoutError as e:
        raise UserError(f"{nb.name}: a cell exceeded timeout_s={cfg.timeout_s}: "
                        f"{_first_line(str(e))} [executed copy: {out}]") from None
    finally:
        if env_before is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = env_before
    html = export_html(out, html_path(out, bool(cfg.out)))
    print(f"{nb.name}: ok in {time.perf_counter() - t0:.1f} s ({cfg.profile}) -> {out}, {html}",
          file=sys.stderr)
    return out


def html_path(executed: str | Path, custom: bool = False) -> Path:
    """Where the HTML copy of an executed notebook goes: ``build/<profile>/html/<name>.html``
    beside ``build/<profile>/notebooks/``; for a notebook written elsewhere (``custom``, the
    ``out`` parameter), next to it."""
    p = Path(executed)
    if custom or p.parent.name != "notebooks":
        return p.with_suffix(".html")
    return p.parent.parent / "html" / f"{p.stem}.html"


def export_html(executed: str | Path, target: str | Path) -> Path:
    """Write an executed notebook as one self-contained HTML file (nbconvert's lab
    template, images embedded), atomically; a failure is a :class:`UserError` naming it."""
    import nbconvert
    import nbformat

    from .io import atomic_write_text

    src, dst = Path(executed), Path(target)
    try:
        body, _ = nbconvert.HTMLExporter(embed_images=True).from_notebook_node(
            nbformat.read(src, as_version=4))
    except Exception as e:  # nbformat/nbconvert/jinja raise many kinds; name the file
        raise UserError(f"cannot export {src} to HTML: {type(e).__name__}: "
                        f"{_first_line(str(e))}") from None
    dst.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(dst, body)
    return dst


def _first_line(text: str) -> str:
    for line in str(text).splitlines():
        if line.strip():
            return line.strip()[:160]
    return ""


def strip_outputs(path: str | Path) -> bool:
    """Remove outputs, execution counts and papermill metadata; True if the file changed."""
    from .io import atomic_write_text

    p = Path(path)
    nb = json.loads(p.read_text())
    before = json.dumps(nb, sort_keys=True)
    nb.get("metadata", {}).pop("papermill", None)
    for cell in nb.get("cells", []):
        cell.get("metadata", {}).pop("papermill", None)
        cell.get("metadata", {}).pop("execution", None)
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
    changed = json.dumps(nb, sort_keys=True) != before
    if changed:
        atomic_write_text(p, json.dumps(nb, indent=1, ensure_ascii=False) + "\n")
    return changed


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("notebook", help="the .ipynb to run (its parameters cell gets the profile)")


def _run(cfg: NotebookConfig, args: argparse.Namespace) -> int:
    execute(args.notebook, cfg)
    return 0


COMMAND = Command(
    name="notebook",
    help="run one workbook notebook headless with papermill (what `make figures` calls)",
    config_cls=NotebookConfig,
    run=_run,
    add_arguments=_add_arguments,
)
