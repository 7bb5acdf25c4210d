"""README.md is written by hand, for users: no library code or tool writes it (the generated
results have files of their own: RESULTS.md, data/screening.md, data/mutation.md), it stays
short, names no issue, keeps the two commands, its links resolve, and its claims summary
agrees with the generated claims table."""

from __future__ import annotations

import ast
import importlib.util
import re
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

from pegexplore import paths, report
from pegexplore.report.index_md import INDEX_NAME
from pegexplore.workbook.session import Workbook

ROOT = paths.ROOT
"""The checkout (read before any test moves ``paths.ROOT``)."""
README = ROOT / "README.md"
WRITTEN_ELSEWHERE: frozenset[str] = frozenset()
"""Docs the README links to that are written on other branches; once they are merged this set
is emptied, so that their links are checked too."""
DOCS = ("README.md", "CHANGELOG.md", "RESULTS.md", "docs/simulator.md", "docs/learner.md",
        "docs/learner-health.md", "docs/benchmarks.md", "docs/testing.md",
        "docs/deviations.md", "data/screening.md", "data/mutation.md")
"""The hand-written and generated pages whose relative links must resolve."""
VERDICTS = ("supported", "not supported", "inconclusive")


def _mutation_tool() -> ModuleType:
    """``tools/mutation.py`` as a module (it is a script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("mutation_tool", ROOT / "tools" / "mutation.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mutation_tool"] = mod
    spec.loader.exec_module(mod)
    return mod


def _state(path: Path) -> tuple[bytes, int, int]:
    """What a write would change: the bytes, the inode (an atomic replace) and the mtime."""
    st = path.stat()
    return path.read_bytes(), st.st_ino, st.st_mtime_ns


def test_the_writers_leave_the_readme_alone(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Every writer of generated results, run on a scratch copy of the checkout's README and
    tables (the package's and the tool's root moved there), writes its own file and leaves
    README.md byte for byte, inode and mtime as they were."""
    monkeypatch.setattr(paths, "ROOT", tmp_path)
    shutil.copy2(README, tmp_path / "README.md")
    (tmp_path / "data").mkdir()
    for f in (ROOT / "data").iterdir():
        if f.is_file():
            shutil.copy2(f, tmp_path / "data" / f.name)
    before = _state(tmp_path / "README.md")
    wb = Workbook.open("default", root=tmp_path)
    report.write_report(wb, report.evaluate_claims(wb), notebook="05_replication_report")
    assert report.write_health_results(wb) is not None
    report.write_figure_index(wb)
    tool = _mutation_tool()
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    monkeypatch.setattr(tool, "RESULTS", tmp_path / "data" / "mutation.json")
    monkeypatch.setattr(tool, "TABLE", tmp_path / "data" / "mutation.md")
    (tmp_path / "data" / "mutation.md").unlink()
    assert tool.main(["--report"]) == 0
    assert _state(tmp_path / "README.md") == before
    for name in ("RESULTS.md", "data/screening.md", "data/mutation.md", "figures/README.md",
                 "figures/replication_report.md"):
        assert (tmp_path / name).is_file(), name
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("README.md")) \
        == ["README.md", "figures/README.md"]


def _docstrings(tree: ast.AST) -> set[int]:
    """The ids of the docstring constants of a module and its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def test_no_library_module_or_tool_names_the_readme_or_a_marker() -> None:
    """No string of ``lib/`` or ``tools/`` (docstrings aside) is a README path or a
    generated-block marker; the one ``README.md`` is the figure index's file name
    (``report.index_md.INDEX_NAME``, written in a figures folder)."""
    found = []
    for path in sorted([*(ROOT / "lib").rglob("*.py"), *(ROOT / "tools").glob("*.py")]):
        tree = ast.parse(path.read_text(), str(path))
        skip = _docstrings(tree)
        allowed = {id(node.value) for node in ast.walk(tree)
                   if isinstance(node, ast.Assign) and path.name == "index_md.py"
                   and any(isinstance(t, ast.Name) and t.id == "INDEX_NAME"
                           for t in node.targets)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and id(node) not in skip | allowed
                    and (re.fullmatch(r"(.*/)?README(\.md)?", node.value)
                         or re.search(r"<!--.*:(start|end) -->", node.value))):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value!r}")
    assert not found, found
    assert INDEX_NAME == "README.md"


def test_readme_is_short_and_for_users() -> None:
    """At most 200 lines, the two commands literally, no issue numbers, no generated block."""
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    block = text.split("```bash\n", 1)[1].split("```", 1)[0]
    assert [line.split()[:2] for line in block.splitlines()] == [["make", "test"],
                                                                 ["make", "figures"]]
    assert not re.search(r"\bissues?\s+#?\d+|#\d+\b", text, flags=re.I), \
        re.findall(r".*(?:issue|#\d).*", text, flags=re.I)
    assert "<!--" not in text


@pytest.mark.parametrize("doc", DOCS)
def test_relative_links_resolve(doc: str) -> None:
    """Every relative link of ``doc`` (anchors dropped) names a file or folder of the checkout
    (or one of :data:`WRITTEN_ELSEWHERE`)."""
    path = ROOT / doc
    links = re.findall(r"\]\(([^)\s]+)\)", path.read_text())
    assert links, doc
    broken = []
    for link in links:
        target = link.split("#", 1)[0]
        if not target or re.match(r"[a-z]+:", target):
            continue
        resolved = (path.parent / target).resolve()
        rel = resolved.relative_to(ROOT.resolve()).as_posix()
        if not resolved.exists() and rel not in WRITTEN_ELSEWHERE:
            broken.append(link)
    assert not broken, broken


def _claims_table() -> dict[str, set[str]]:
    """RESULTS.md's claims table: claim id -> the verdicts of its rows."""
    text = (ROOT / "RESULTS.md").read_text().split("\n## Claims\n", 1)[1]
    out: dict[str, set[str]] = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) >= 2 and re.fullmatch(r"C\d+", cells[0].split()[0] if cells[0] else ""):
            out.setdefault(cells[0].split()[0], set()).add(cells[1])
    return out


def test_the_claims_summary_agrees_with_results_md() -> None:
    """The README's summary has one bullet per claim C1-C12, and every verdict it names for a
    claim is the verdict of one of that claim's rows in RESULTS.md."""
    judged = _claims_table()
    assert set(judged) == {f"C{i}" for i in range(1, 13)}
    bullets = re.findall(r"^- \*\*(C\d+)\*\* (.*?)(?=^- |^\n|\Z)", README.read_text(),
                         flags=re.M | re.S)
    assert [c for c, _ in bullets] == [f"C{i}" for i in range(1, 13)]
    for claim, body in bullets:
        said = set(re.findall(r"\*(" + "|".join(VERDICTS) + r")\*", body))
        assert said, claim
        assert said <= judged[claim], (claim, said, judged[claim])


def test_the_simulator_page_lists_the_geometry_as_it_is() -> None:
    """docs/simulator.md's parameter table is ``geometry.parameter_table()`` (the constants'
    values and comments), so a changed constant cannot leave the page behind."""
    from pegexplore.envs.geometry import parameter_table

    assert parameter_table() in (ROOT / "docs" / "simulator.md").read_text(), \
        "docs/simulator.md: paste pegexplore.envs.geometry.parameter_table() into its table"
