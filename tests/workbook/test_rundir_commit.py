"""The commit a run records: the notebooks' clean filter does not make it ``unknown``."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from pegexplore.rundir import git_commit


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=root, check=True, capture_output=True,
                          text=True).stdout.strip()


NOTEBOOK = '{"cells": []}\n'


@pytest.fixture
def repo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A repository whose notebooks go through a clean filter slower than git_commit's 10-s
    timeout (as nbstripout is, one Python start per notebook, on a loaded machine)."""
    monkeypatch.delenv("PEGEXPLORE_COMMIT", raising=False)
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "config", "user.email", "t@example.org")
    _git(tmp_path, "config", "user.name", "t")
    (tmp_path / ".gitattributes").write_text("*.ipynb filter=nbstripout\n")
    (tmp_path / "a.ipynb").write_text(NOTEBOOK)
    (tmp_path / "b.txt").write_text("b\n")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-q", "-m", "x")
    _git(tmp_path, "config", "filter.nbstripout.clean", "sleep 30; cat")
    _git(tmp_path, "config", "filter.nbstripout.required", "true")
    return tmp_path


def test_a_touched_notebook_leaves_the_commit_clean_and_known(repo: Path) -> None:
    sha = _git(repo, "rev-parse", "HEAD")
    (repo / "a.ipynb").touch()  # new timestamp, same content: git would run the filter
    assert git_commit(repo) == sha


def test_changes_make_it_dirty(repo: Path) -> None:
    sha = _git(repo, "rev-parse", "HEAD")
    (repo / "a.ipynb").write_text('{"cells": [1]}\n')
    assert git_commit(repo) == sha + "+dirty"
    (repo / "a.ipynb").write_text(NOTEBOOK)
    (repo / "b.txt").write_text("changed\n")
    assert git_commit(repo) == sha + "+dirty"


def test_outside_git_it_is_unknown_and_a_driver_commit_wins(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PEGEXPLORE_COMMIT", raising=False)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))
    assert git_commit(tmp_path) == "unknown"
    monkeypatch.setenv("PEGEXPLORE_COMMIT", "abc123")
    assert git_commit(tmp_path) == "abc123"
