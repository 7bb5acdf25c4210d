"""The interactive workbook: every notebook run through a kernel that `make lab` started.

`make lab` is started for real (on a free port, as root or not) with the environment a user
has after the Makefile's exports, MPLBACKEND=Agg included: the server must drop it. Each
notebook then runs, cell by cell, in a `pegexplore` kernel that this server started (REST API,
then jupyter_client on the kernel's connection file), as Run All in JupyterLab does, on a copy
of the checkout's notebooks, tables, figures and RESULTS.md (``PEGEXPLORE_ROOT``) held in a
scratch git repository with the nbstripout filter of `make git-filter`, and saved through the server
as JupyterLab saves. The test asserts that each notebook displays one ``image/png`` per
figure it saves (and the tour its GIF), that no cell fails, and that afterwards ``git status``
is clean: notebooks, figures, tables, manifest and RESULTS.md.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

import nbformat
import pytest

REPO = Path(__file__).resolve().parents[1]
PY = REPO / ".venv" / "bin" / "python"
NOTEBOOKS = sorted(p.name for p in (REPO / "notebooks").glob("*.ipynb"))

pytestmark = [
    pytest.mark.skipif(not PY.is_file() or shutil.which("git") is None
                       or shutil.which("make") is None,
                       reason="needs the workbook's .venv, git and make"),
    # one module fixture runs all six notebooks (about 2 minutes on a quiet 2-core machine;
    # the first test's timeout includes it, so give a loaded machine room)
    pytest.mark.timeout(1800),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=root, check=True, capture_output=True,
                          text=True).stdout


def _scratch_checkout(root: Path) -> None:
    """A git repository holding what a fresh clone holds of the workbook's outputs."""
    for name in ("notebooks", "figures"):
        shutil.copytree(REPO / name, root / name)
    shutil.copytree(REPO / "data", root / "data", ignore=shutil.ignore_patterns("runs"))
    for name in ("RESULTS.md", ".gitignore", ".gitattributes"):
        shutil.copy2(REPO / name, root / name)
    _git(root, "init", "-q")
    _git(root, "config", "user.email", "test@example.invalid")
    _git(root, "config", "user.name", "test")
    subprocess.run(["make", "-s", "-C", str(root), "-f", str(REPO / "Makefile"), "git-filter",
                    f"PY={PY}"], check=True, capture_output=True)
    _git(root, "add", "-A")
    _git(root, "commit", "-q", "-m", "committed state")
    assert _git(root, "status", "--porcelain") == ""


class Lab:
    """`make lab` running on a free port, with its URL and token."""

    def __init__(self, root: Path):
        self.runtime = root / "runtime"
        self.log = root / "lab.log"
        port = _free_port()
        env = {**os.environ, "PEGEXPLORE_ROOT": str(root / "checkout"),
               "JUPYTER_RUNTIME_DIR": str(self.runtime), "MPLBACKEND": "Agg",
               "PYTHONPATH": str(REPO / "lib"),
               # a user's kernel reads the committed selection, not the tests' empty one
               "PEGEXPLORE_SELECTION": str(REPO / "lib" / "pegexplore" / "selected.toml")}
        env.pop("JUPYTER_TOKEN", None)
        with self.log.open("w") as out:  # a file, not a pipe: the server logs a lot
            self.proc = subprocess.Popen(  # the Makefile's `lab`, run in the scratch checkout
                ["make", "-s", "-C", str(root / "checkout"), "-f", str(REPO / "Makefile"),
                 "-o", str(REPO / ".venv" / ".installed"), f"VENV={REPO / '.venv'}", "lab",
                 f"LAB_PORT={port}", "LAB_ARGS=--ServerApp.open_browser=False"],
                env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            text = self.log.read_text()
            m = re.search(r"open (http://localhost:(\d+)/lab\?token=(\w+))", text)
            if m and self._up(f"http://localhost:{port}", m.group(3)):
                self.url, self.base, self.token = m.group(1), f"http://localhost:{port}", \
                    m.group(3)
                assert m.group(2) == str(port) and text.lstrip().startswith("JupyterLab")
                return
            if self.proc.poll() is not None:
                raise AssertionError(f"make lab exited ({self.proc.returncode}):\n{text}")
            time.sleep(0.5)
        self.close()
        raise AssertionError(f"make lab did not come up in 90 s:\n{self.log.read_text()}")

    @staticmethod
    def _up(base: str, token: str) -> bool:
        try:
            req = urllib.request.Request(f"{base}/api/status",
                                         headers={"Authorization": f"token {token}"})
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status == 200
        except OSError:
            return False

    def api(self, method: str, path: str, body: dict[str, Any] | None = None) -> Any:
        req = urllib.request.Request(
            f"{self.base}{path}", method=method,
            data=json.dumps(body).encode() if body is not None else None,
            headers={"Authorization": f"token {self.token}",
                     "Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=60) as r:
            data = r.read()
        return json.loads(data) if data else None

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)  # make, its shell and the server
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


PROBE = """import matplotlib
import matplotlib.pyplot as plt
plt.figure(); plt.plot([1, 2])
print(matplotlib.get_backend(), matplotlib.is_interactive())"""
"""Typed into the kernel after the notebook: a plain pyplot figure must still display."""


def run_notebook(lab: Lab, path: Path) -> nbformat.NotebookNode:
    """Run All: every code cell of ``path`` in a fresh `pegexplore` kernel of ``lab``; the
    notebook with its outputs, as JupyterLab would save it; then :data:`PROBE` in the same
    kernel (its outputs in ``metadata.probe``)."""
    from jupyter_client import BlockingKernelClient

    nb = nbformat.read(path, as_version=4)
    kernel = lab.api("POST", "/api/kernels", {"name": "pegexplore", "path": path.name})
    kc = BlockingKernelClient(connection_file=str(lab.runtime / f"kernel-{kernel['id']}.json"))
    kc.load_connection_file()
    kc.start_channels()
    try:
        for attempt in range(60):  # without a kernel manager, a heartbeat not yet answering
            try:                   # reads as "kernel died": try again
                kc.wait_for_ready(timeout=120)
                break
            except RuntimeError:
                if attempt == 59:
                    raise
                time.sleep(1)
        info = kc.kernel_info(reply=True)["content"]
        nb.metadata["language_info"] = info["language_info"]
        for cell in nb.cells:
            if cell.cell_type != "code":
                continue
            outputs: list[Any] = []

            def hook(msg: dict[str, Any], outputs: list[Any] = outputs) -> None:
                if msg["msg_type"] in ("stream", "display_data", "execute_result", "error"):
                    outputs.append(nbformat.v4.output_from_msg(msg))

            t0 = time.perf_counter()
            reply = kc.execute_interactive(cell.source, output_hook=hook, timeout=600)
            if time.perf_counter() - t0 > 10:
                print(f"  {path.name} cell {reply['content'].get('execution_count')}: "
                      f"{time.perf_counter() - t0:.0f} s")
            cell.outputs = outputs
            cell.execution_count = reply["content"].get("execution_count")
            cell.metadata["execution"] = {"iopub.status.idle": "2026-01-01T00:00:00Z"}
        probe: list[Any] = []
        kc.execute_interactive(PROBE, timeout=120, output_hook=lambda m: probe.append(
            nbformat.v4.output_from_msg(m)) if m["msg_type"] in ("stream", "display_data",
                                                                 "execute_result") else None)
    finally:
        kc.stop_channels()
        lab.api("DELETE", f"/api/kernels/{kernel['id']}")
    nb.metadata["probe"] = probe
    return nb


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    checkout = root / "checkout"
    checkout.mkdir()
    _scratch_checkout(checkout)
    lab = Lab(root)
    try:
        executed = {}
        for name in NOTEBOOKS:
            t0 = time.perf_counter()
            before = _figure_files(checkout)
            executed[name] = nb = run_notebook(lab, checkout / "notebooks" / name)
            after = _figure_files(checkout)
            probe = nb.metadata.pop("probe")
            lab.api("PUT", f"/api/contents/{name}",  # JupyterLab's save
                    {"type": "notebook", "format": "json", "content": nb})
            nb.metadata["probe"] = probe
            nb.metadata["saved_pngs"] = sorted(p for p, t in after.items() if before.get(p) != t)
            print(f"{name}: run all + save in {time.perf_counter() - t0:.1f} s")
    finally:
        lab.close()
    return checkout, executed, lab.log.read_text()


def _figure_files(checkout: Path) -> dict[str, int]:
    """Every PNG under the checkout's figure folders -> its modification time (ns)."""
    return {str(p.relative_to(checkout)): p.stat().st_mtime_ns
            for p in checkout.glob("figures/**/*.png")}


def _outputs(nb: nbformat.NotebookNode) -> list[Any]:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_displays_every_figure_it_saves(lab_run, name) -> None:
    _, executed, _ = lab_run
    nb = executed[name]
    errors = [f"{o.ename}: {o.evalue}" for o in _outputs(nb) if o.output_type == "error"]
    assert not errors, f"{name}: {errors}"
    # the PNGs the run wrote (a figure saved inside a library call or under a condition, e.g.
    # a v1 figure once its table exists, counts as the notebook wrote it)
    saves = len(nb.metadata["saved_pngs"])
    assert saves >= sum(c.source.count(".save_figure(") for c in nb.cells
                        if c.cell_type == "code" and "if " not in c.source), name
    pngs = [o for o in _outputs(nb) if "image/png" in o.get("data", {})]
    assert len(pngs) == saves, f"{name}: {len(pngs)} figures displayed, {saves} saved " \
        f"({nb.metadata['saved_pngs']})"
    gifs = sum(c.source.count(".save_gif(") for c in nb.cells if c.cell_type == "code")
    assert sum("image/gif" in o.get("data", {}) for o in _outputs(nb)) == gifs, name
    texts = [o.get("data", {}).get("text/plain", "") for o in _outputs(nb)]
    assert not any("PosixPath(" in t for t in texts), f"{name} prints paths, not figures"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_the_kernel_draws_inline_after_the_notebook(lab_run, name) -> None:
    """make lab's kernel has the inline backend (no MPLBACKEND=Agg) and interactive mode is
    still on after the notebook's figures: a plain ``plt.plot`` displays."""
    probe = lab_run[1][name].metadata["probe"]
    text = "".join(o.get("text", "") for o in probe if o.output_type == "stream")
    assert "matplotlib_inline" in text and "True" in text, (name, text)
    assert sum("image/png" in o.get("data", {}) for o in probe) == 1, name


def test_every_notebook_ends_with_its_verdicts(lab_run) -> None:
    _, executed, _ = lab_run
    for name, nb in executed.items():
        if name == "00_tour.ipynb":  # judges no claim
            continue
        tables = ["".join(o.get("data", {}).get("text/html", "") for o in c.outputs)
                  for c in nb.cells if c.cell_type == "code"]
        last = [t for t in tables if t][-1]
        assert re.search(r"<th[^>]*>verdict</th>", last), name  # a pandas Styler's header
        assert re.search("supported|inconclusive|not yet judged", last), name


def test_tour_says_whether_its_episodes_are_expected_to_succeed(lab_run) -> None:
    _, executed, _ = lab_run
    md = "".join(o.get("data", {}).get("text/markdown", "")
                 for o in _outputs(executed["00_tour.ipynb"]))
    assert re.search(r"\d+ of the tour's \d+ episodes", md)
    assert "expected to succeed" in md or "may succeed" in md


def test_run_all_and_save_leaves_git_status_clean(lab_run) -> None:
    checkout = lab_run[0]
    status = _git(checkout, "status", "--porcelain", "--untracked-files=all")
    assert status == "", f"running the notebooks changed the checkout:\n{status}"


def test_make_lab_allows_root_only_as_root() -> None:
    out = subprocess.run(["make", "-n", "-s", "-C", str(REPO), "-o", ".venv/.installed", "lab"],
                         capture_output=True, text=True, check=True).stdout
    assert ("--allow-root" in out) == (os.getuid() == 0)
    assert "env -u MPLBACKEND" in out
