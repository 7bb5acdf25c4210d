"""tools/mutation.py (`make mutation`): the score it reports, the equivalents it
reads, its table (data/mutation.md) and the recheck's guards. No mutmut run here (minutes per
module)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mutation():
    spec = importlib.util.spec_from_file_location("mutation_tool", ROOT / "tools" / "mutation.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mutation_tool"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_every_listed_equivalent_is_a_mutant_name_of_a_module(mutation) -> None:
    """The equivalents file parses to mutant names of the modules `make mutation` scores (a
    typo in a name would silently count the mutant as a survivor)."""
    names = mutation.equivalents()
    assert names
    dotted = {f"pegexplore.{src.removesuffix('.py').rstrip('/').replace('/', '.')}."
              for src, _ in mutation.MODULES.values()}
    assert all(any(n.startswith(d) for d in dotted) for n in names), \
        sorted(n for n in names if not any(n.startswith(d) for d in dotted))
    survivors = (ROOT / "tests" / "mutation_equivalents.md").read_text().split(
        "## Survivors not killed yet", 1)[-1]
    assert not any(f"`{n}`" in survivors for n in names)  # a name in one list only


def test_scores_table_marks_scores_against_the_target(mutation) -> None:
    base = {"tests": ["t.py"], "equivalent": 2, "date": "2026-12-17", "seconds": 600}
    results = {"stats": {**base, "mutants": 100, "killed": 79, "survived": 19, "score": 79 / 98,
                         "unchecked": 0},
               "learner.replay": {**base, "mutants": 50, "killed": 48, "survived": 0,
                                  "score": 1.0, "unchecked": 25}}
    block = mutation.scores_table(results)
    rows = {line.split(" | ")[0].strip("| `"): line for line in block.splitlines()[2:]}
    assert "81% ok" in rows["stats/"]  # 79 / (100 - 2) = 80.6%
    replay = rows["learner/replay.py"]
    assert "50 of 75 (partial)" in replay and "100% ok" in replay
    assert "not run yet" in rows["report/"]
    results["stats"]["score"] = 0.79
    assert "79% **below**" in mutation.scores_table(results)
    assert len(rows) == len(mutation.MODULES)


def test_committed_table_is_written_whole_from_the_json(mutation, tmp_path,
                                                       monkeypatch) -> None:
    """data/mutation.md is what the tool makes of data/mutation.json; ``--report`` writes it
    whole (a stale file is replaced, nothing else is written)."""
    committed = ROOT / "data" / "mutation.md"
    assert committed.read_text() == mutation.scores_markdown(mutation.load_results()), \
        "data/mutation.md is stale: python tools/mutation.py --report"
    monkeypatch.setattr(mutation, "RESULTS", tmp_path / "mutation.json")
    monkeypatch.setattr(mutation, "TABLE", tmp_path / "mutation.md")
    (tmp_path / "mutation.json").write_text((ROOT / "data" / "mutation.json").read_text())
    (tmp_path / "mutation.md").write_text("stale\n")
    assert mutation.main(["--report"]) == 0
    assert (tmp_path / "mutation.md").read_text() == committed.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mutation.json", "mutation.md"]


def test_select_tests_rewrites_only_the_selection(mutation, tmp_path) -> None:
    toml = tmp_path / "pyproject.toml"
    toml.write_text('[tool.mutmut]\npytest_add_cli_args_test_selection = ["tests/a.py", "-m", '
                    '"not slow"]\nuse_git_change_detection = false\n')
    mutation._select_tests(tmp_path, ["a.py", "b.py"])
    assert toml.read_text() == (
        '[tool.mutmut]\npytest_add_cli_args_test_selection = ["tests/a.py", "tests/b.py", '
        '"-m", "not slow"]\nuse_git_change_detection = false\n')


def test_recheck_refuses_without_a_run_or_after_the_module_changed(mutation, tmp_path,
                                                                   monkeypatch) -> None:
    monkeypatch.setattr(mutation, "ROOT", tmp_path)
    (tmp_path / "lib" / "pegexplore" / "learner").mkdir(parents=True)
    (tmp_path / "lib" / "pegexplore" / "learner" / "replay.py").write_text("x = 1\n")
    with pytest.raises(SystemExit, match=r"no finished mutmut run of learner\.replay"):
        mutation.recheck("learner.replay")
    work = tmp_path / "build" / "mutation" / "learner.replay"
    (work / "src" / "pegexplore" / "learner").mkdir(parents=True)
    (work / "src" / "pegexplore" / "learner" / "replay.py").write_text("x = 2\n")
    (work / "survivors.txt").write_text("")
    with pytest.raises(SystemExit, match="changed since the run"):
        mutation.recheck("learner.replay")


def test_unknown_module_is_a_one_line_error(mutation, capsys) -> None:
    assert mutation.main(["nonsense"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown module(s) nonsense" in err


def test_a_recheck_adds_its_outcome_to_the_last_count(mutation, tmp_path) -> None:
    """Rechecked survivors that are killed now or listed as equivalent since leave
    "survived"; the other mutants keep the last count's status (mutmut may forget them), and
    the survivors left are written back."""
    last = {"module": "report", "mutants": 10, "equivalent": 1, "killed": 6, "survived": 3,
            "unchecked": 0, "seconds": 100, "workers": 2}
    names = ["m__mutmut_1", "m__mutmut_2", "m__mutmut_3"]
    statuses = {"m__mutmut_1": "killed", "m__mutmut_2": "survived", "m__mutmut_3": "survived",
                "m__mutmut_4": "not checked"}
    out = tmp_path / "survivors.txt"
    r = mutation.merge_recheck(last, names, statuses, {"m__mutmut_3"}, 160.4, out)
    assert (r["killed"], r["equivalent"], r["survived"], r["mutants"]) == (7, 2, 1, 10)
    assert r["score"] == round(7 / 8, 4) and r["seconds"] == 160 and r["workers"] == 2
    assert r["tests"] == mutation.MODULES["report"][1]
    assert out.read_text() == "m__mutmut_2: survived\n"


def test_jobs_below_one_is_a_one_line_error(mutation, capsys) -> None:
    assert mutation.main(["--jobs", "0", "learner.replay"]) == 2
    assert capsys.readouterr().err == "error: --jobs must be at least 1, got 0\n"
