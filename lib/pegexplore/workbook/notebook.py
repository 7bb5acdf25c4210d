"""``pegexplore notebook``: run one workbook notebook headless with papermill.

What ``make figures`` calls for each notebook. Before any cell runs, the parameters are validated
(:class:`NotebookConfig`; an unknown profile or a parameter of the wrong type fails here, so no
run starts); the notebook gets those of them its ``parameters`` cell declares
(:func:`declared_parameters`). A failing cell fails the command with the notebook and the cell
named on one line; a cell that exceeds ``timeout_s`` is reported the same way (papermill does
not mark it).
The executed notebook goes to a build folder that is not committed
(``build/<profile>/notebooks/``), and an HTML copy of it to ``build/<profile>/html/`` so the
results can be browsed without starting Jupyter.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import TextIO

from ..config import Config, require
from ..errors import UserError
from .profiles import PROFILE_NAMES, load_profile

KERNEL = "pegexplore"
"""The Jupyter kernel ``make setup`` registers for the workbook's venv."""


@dataclasses.dataclass(frozen=True)
class NotebookConfig(Config):
    """How ``pegexplore notebook NOTEBOOK`` runs a notebook."""

    profile: str = "default"
    """Experiment scale: smoke, quick, default or paper
    (``lib/pegexplore/workbook/profiles/*.toml``)."""
    out: str = ""
    """Executed notebook path; empty = ``build/<profile>/notebooks/<name>.ipynb``."""
    timeout_s: int = 4 * 3600
    """Per-cell execution timeout in seconds (a timed-out cell fails the run, named)."""
    workers: int = 2
    """Parallel worker processes for the notebook's sweeps (passed if it declares ``workers``)."""
    ray_address: str = ""
    """Run the sweeps on this Ray cluster instead of local processes (``paper`` profile;
    passed if the notebook declares ``ray_address``)."""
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
    offered = {"profile": cfg.profile, "workers": cfg.workers, "ray_address": cfg.ray_address}
    declared = declared_parameters(nb)
    params = {k: v for k, v in offered.items() if k in declared}
    t0 = time.perf_counter()
    env_before = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "Agg"
    try:
        pm.execute_notebook(
            str(nb), str(out), parameters=params, kernel_name=cfg.kernel, cwd=str(nb.parent),
            progress_bar=sys.stderr.isatty(), execution_timeout=cfg.timeout_s,
            stderr_file=CostLines(sys.stderr),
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


def declared_parameters(notebook: str | Path) -> set[str]:
    """The names the notebook's ``parameters``-tagged cell assigns (papermill's inspection,
    which reads the cell without running it); empty without such a cell. Only these are
    passed, so papermill warns of no unknown parameter and a notebook declares no parameter
    it ignores."""
    from papermill.inspection import inspect_notebook

    return set(inspect_notebook(str(notebook)))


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

    from ..io import atomic_write_text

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


class CostLines:
    """A stream for papermill's ``stderr_file``: passes on the lines of the notebook's stderr
    that say what a sweep is about to cost (``Workbook.run``'s estimate, ``run_sweeps``' plan),
    so that ``make figures`` shows them before the runs start; the rest (progress bars) stays
    in the executed notebook."""

    def __init__(self, out: TextIO):
        self.out = out

    def write(self, text: str) -> int:
        for line in str(text).splitlines():
            if "run(s) to do" in line or (line.startswith("sweep ") and "to run" in line):
                self.out.write(line.strip() + "\n")
        return len(text)

    def flush(self) -> None:
        self.out.flush()


def _first_line(text: str) -> str:
    for line in str(text).splitlines():
        if line.strip():
            return line.strip()[:160]
    return ""


STRIP_KEYS = ("metadata.papermill", "cell.metadata.papermill")
"""Metadata removed from committed notebooks besides nbstripout's defaults (cell timings,
widgets, ...): papermill's timings. The kernel's ``language_info`` is kept: JupyterLab writes
it into the notebook when the kernel starts, and a notebook committed without it (or with
another Python version's) opens marked unsaved. The git filter of ``make git-filter`` and the
save hook of ``make lab`` both use these."""


def strip_notebook(nb: dict) -> dict:
    """``nb`` (a notebook dict, changed in place) as committed: nbstripout's stripping (no
    outputs, no execution counts, its default metadata keys and :data:`STRIP_KEYS`), cell
    ids kept."""
    import nbformat
    from nbstripout._utils import strip_output

    node = nbformat.from_dict(nb)
    stripped = strip_output(node, keep_output=False, keep_count=False, keep_id=True,
                            extra_keys=_nbstripout_keys())
    nb.clear()
    nb.update(stripped)
    return nb


def _nbstripout_keys() -> list[str]:
    return ["metadata.signature", "metadata.widgets", "cell.metadata.collapsed",
            "cell.metadata.ExecuteTime", "cell.metadata.execution",
            "cell.metadata.heading_collapsed", "cell.metadata.hidden",
            "cell.metadata.scrolled", *STRIP_KEYS]


def strip_before_save(model: dict, **kwargs: object) -> None:
    """Jupyter's ``FileContentsManager.pre_save_hook`` (set by ``make lab``): a notebook is
    saved stripped, so Run All + save in JupyterLab leaves the committed file as it was (a git
    clean filter alone cannot: git reports a file whose size changed as modified)."""
    if model.get("type") == "notebook" and isinstance(model.get("content"), dict):
        strip_notebook(model["content"])


def strip_outputs(path: str | Path) -> bool:
    """Strip the notebook at ``path`` as committed (:func:`strip_notebook`); True if the file
    changed."""
    import nbformat

    from ..io import atomic_write_text

    p = Path(path)
    text = p.read_text()
    nb = strip_notebook(json.loads(text))
    new = nbformat.writes(nbformat.from_dict(nb)) + "\n"
    if new != text:
        atomic_write_text(p, new)
    return new != text
