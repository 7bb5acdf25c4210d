"""`make mutation`: the mutation score of the modules that carry the paper's equations and the
verdicts, one mutmut run per module against its own test files.

Each module is mutated in a scratch copy of the package (``build/mutation/<module>/``: mutmut
imports the mutated code from ``mutants/src``, so the copy uses a ``src/`` layout), with one
worker (the machine is shared). The score of a module is

    killed / (mutants - equivalent)

where "killed" includes timeouts (the mutant made the tests hang) and the equivalent mutants
are the ones listed in ``tests/mutation_equivalents.md`` (a mutant name per bullet, with the
reason; they cannot be killed by any test). Results go to ``data/mutation.json`` (merged per
module, so modules can be run one at a time) and its table, ``data/mutation.md`` (written
whole); survivors of the last run of each module are listed in
``build/mutation/<module>/survivors.txt`` (``mutmut show NAME`` in that folder prints a
survivor's diff).

Usage: ``python tools/mutation.py [MODULE ...]`` (default: all of :data:`MODULES`);
``--resume`` goes on with interrupted runs, ``--collect SECONDS`` counts what an interrupted
run checked, ``--recheck`` runs the last run's survivors again against today's test files (after
new tests were written for them; the module's source must be unchanged since that run),
``--report`` only rewrites ``data/mutation.md`` from ``data/mutation.json``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.80
"""Score target per module."""

MODULES: dict[str, tuple[str, list[str]]] = {
    # name: (source file under lib/pegexplore, or a package folder ending in "/": every module
    # in it; the test files that target it, under tests/)
    "learner.layers": ("learner/layers.py", ["learner/test_networks.py"]),
    "learner.ensemble": ("learner/ensemble.py", ["learner/test_networks.py"]),
    "learner.networks": ("learner/networks.py", ["learner/test_networks.py"]),
    "learner.ucb": ("learner/ucb.py", ["learner/test_networks.py"]),
    "learner.config": ("learner/config.py", ["learner/test_learner.py"]),
    "learner.update_start": ("learner/update_start.py", ["learner/test_learner.py"]),
    "learner.targets": ("learner/targets.py", ["learner/test_learner.py"]),
    "learner.agent": ("learner/agent.py", ["learner/test_learner.py"]),
    "learner.replay": ("learner/replay.py", ["learner/test_replay.py"]),
    "planner": ("exploration/planner.py", ["exploration/test_planner.py"]),
    "exploration": ("exploration/explorer.py", ["exploration/test_explorer.py"]),
    "exploration.follower": ("exploration/follower.py", ["exploration/test_explorer.py"]),
    "exploration.config": ("exploration/config.py", ["exploration/test_exploration_config.py"]),
    "steering": ("exploration/steering.py", ["exploration/test_steering.py"]),
    "ddpg.noise": ("ddpg/noise.py", ["test_ddpg_noise.py"]),
    "ddpg.agent": ("ddpg/agent.py", ["test_ddpg_noise.py", "test_ddpg_train.py"]),
    "ddpg.demos": ("ddpg/demos.py", ["test_ddpg_demos.py"]),
    "stats": ("stats/", ["test_stats.py", "test_stats_contracts.py"]),
    "report": ("report/", [*(f"report/test_{m}.py" for m in (
        "claims", "claims_fig3", "claims_later", "context", "formatting", "index_md", "results",
        "results_fig3", "results_fig5", "results_health", "results_later", "screening_md")),
        "test_results_md.py", "workbook/test_figures.py", "test_selected_learner_figures.py",
        "test_later_figures_per_learner.py"]),
}
KILLED = {"killed", "timeout", "caught by type check", "segfault"}
EQUIVALENTS = ROOT / "tests" / "mutation_equivalents.md"
RESULTS = ROOT / "data" / "mutation.json"
TABLE = ROOT / "data" / "mutation.md"
"""The scores as a markdown table (:func:`write_table`), beside ``data/mutation.json``."""


def equivalents() -> set[str]:
    """Mutant names listed in tests/mutation_equivalents.md (a backquoted name per bullet)."""
    if not EQUIVALENTS.is_file():
        return set()
    text = EQUIVALENTS.read_text().split("\n## Equivalent", 1)[-1].split("\n## ", 1)[0]
    return set(re.findall(r"^- `([^`]+__mutmut_\d+)`", text, re.M))


def prepare(name: str, work: Path) -> None:
    """Lay out ``work`` as a src-layout copy with a pyproject.toml that scopes mutmut."""
    source, tests = MODULES[name]
    if work.exists():
        shutil.rmtree(work)
    (work / "src").mkdir(parents=True)
    shutil.copytree(ROOT / "lib" / "pegexplore", work / "src" / "pegexplore",
                    ignore=shutil.ignore_patterns("__pycache__"))
    # every test module is copied, subfolders and tests/data included (some import helpers
    # from others: test_ddpg_train imports test_ddpg_demos); only ``tests`` are run
    # (pytest_add_cli_args_test_selection below)
    shutil.copytree(ROOT / "tests", work / "tests",
                    ignore=shutil.ignore_patterns("__pycache__", ".hypothesis"))
    # what the report's tests read: the committed tables of every profile (not the local run
    # folders), figures, notebooks, the Makefile (its rules) and RESULTS.md
    shutil.copytree(ROOT / "data", work / "data",
                    ignore=lambda d, names: ["runs"] if Path(d) == ROOT / "data" else [])
    shutil.copytree(ROOT / "figures", work / "figures")
    shutil.copytree(ROOT / "notebooks", work / "notebooks",
                    ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    for f in ("Makefile", "RESULTS.md"):
        shutil.copy2(ROOT / f, work / f)
    (work / "pyproject.toml").write_text(f"""[tool.pytest.ini_options]
markers = ["slow: long tests", "ray: needs the optional ray extra"]
addopts = "-p no:cacheprovider"

[tool.mutmut]
source_paths = ["src"]
only_mutate = ["src/pegexplore/{source}{'*' if source.endswith('/') else ''}"]
{_selection_line(tests)}
also_copy = ["tests/data"]
use_git_change_detection = false
""")


def _copy_tests(work: Path) -> None:
    """Every test module (and conftest.py, subfolders included) of the checkout into
    ``work/tests`` and, when a run made it, into ``work/mutants/tests`` (where mutmut runs
    them)."""
    for dest in (work / "tests", work / "mutants" / "tests"):
        if dest.is_dir():
            for f in ROOT.joinpath("tests").rglob("*.py"):
                target = dest / f.relative_to(ROOT / "tests")
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, target)


def _selection_line(tests: list[str]) -> str:
    """mutmut's setting that runs only ``tests`` (fast ones) on each mutant."""
    return ("pytest_add_cli_args_test_selection = ["
            + ", ".join(f'"tests/{t}"' for t in tests) + ', "-m", "not slow"]')


def _select_tests(work: Path, tests: list[str]) -> None:
    """Point mutmut's test selection in ``work`` (and its ``mutants`` copy) at ``tests``: a
    module's test files may have grown since its run."""
    line = _selection_line(tests)
    for toml in (work / "pyproject.toml", work / "mutants" / "pyproject.toml"):
        if toml.is_file():
            toml.write_text(re.sub(r"^pytest_add_cli_args_test_selection = .*$", line,
                                   toml.read_text(), flags=re.M))


def _env(work: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PEGEXPLORE_ROOT=str(work),
               MPLBACKEND="Agg")
    return env


def run_module(name: str, resume: bool = False, jobs: int = 1) -> dict:
    """One mutmut run; returns the module's counts. ``resume``: keep an interrupted run's
    folder, so mutmut checks only the mutants it has not checked yet (the time recorded for a
    partial result of that run, by ``--collect`` or ``--recheck``, is added); ``jobs``: mutmut's
    parallel workers."""
    work = ROOT / "build" / "mutation" / name
    before = 0
    if not (resume and (work / "mutants").is_dir()):
        prepare(name, work)
    else:
        last = load_results().get(name, {})
        before = last.get("seconds", 0) if last.get("unchecked") else 0
    t0 = time.perf_counter()
    _mutmut_run(name, work, append=resume, jobs=jobs)
    return collect(name, before + time.perf_counter() - t0) | {"workers": jobs}


def _mutmut_run(name: str, work: Path, mutants: list[str] | None = None,
                append: bool = True, jobs: int = 1) -> None:
    """``mutmut run`` in ``work`` with ``jobs`` workers (only ``mutants`` when given), its
    output in ``work/mutmut.log``; a one-line error when it fails."""
    with (work / "mutmut.log").open("a" if append else "w") as log:
        proc = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(jobs),
                               *(mutants or [])], cwd=work, env=_env(work), stdout=log,
                              stderr=subprocess.STDOUT, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"error: mutmut failed on {name} (see {work / 'mutmut.log'})")


def _source_bytes(path: Path) -> dict[str, bytes]:
    """The bytes of a module, or of every module of a package folder, by relative path."""
    if path.is_dir():
        return {p.relative_to(path).as_posix(): p.read_bytes() for p in sorted(path.rglob("*.py"))
                if "__pycache__" not in p.parts}
    return {path.name: path.read_bytes()}


def recheck(name: str, jobs: int = 1) -> dict:
    """Run the survivors of the last count of ``name`` again with today's test files and add
    the outcome to that count: the other mutants keep their status (tests were only added;
    mutmut itself may forget their results when the test selection grows, so they are taken
    from ``data/mutation.json``). Returns the module's counts, the recheck's time added."""
    work = ROOT / "build" / "mutation" / name
    source = MODULES[name][0]
    copy = work / "src" / "pegexplore" / source
    last = load_results().get(name)
    if not (work / "survivors.txt").is_file() or not copy.exists() or last is None:
        raise SystemExit(f"error: no finished mutmut run of {name} in {work} (run it first)")
    if _source_bytes(copy) != _source_bytes(ROOT / "lib" / "pegexplore" / source):
        raise SystemExit(f"error: lib/pegexplore/{source} changed since the run in {work}: "
                         "its mutant names no longer apply; run the module again")
    names = [line.split(": ", 1)[0] for line in (work / "survivors.txt").read_text().splitlines()
             if line.strip()]
    _copy_tests(work)
    _select_tests(work, MODULES[name][1])
    t0 = time.perf_counter()
    if names:
        _mutmut_run(name, work, names, jobs=jobs)
    return merge_recheck(last, names, _statuses(work), equivalents(),
                         last["seconds"] + time.perf_counter() - t0, work / "survivors.txt")


def merge_recheck(last: dict, names: list[str], statuses: dict[str, str], equiv: set[str],
                  seconds: float, survivors: Path) -> dict:
    """The counts ``last`` after rechecking its survivors ``names`` (their new ``statuses``):
    those killed now or listed as equivalent since move out of "survived"; the survivors left
    are written to ``survivors``."""
    now_equiv = [m for m in names if m in equiv]
    killed = [m for m in names if m not in equiv and statuses.get(m) in KILLED]
    left = sorted(m for m in names if m not in equiv and statuses.get(m) not in KILLED)
    survivors.write_text("".join(f"{m}: {statuses.get(m, 'not checked')}\n" for m in left))
    n_equiv, n_killed = last["equivalent"] + len(now_equiv), last["killed"] + len(killed)
    scored = last["mutants"] - n_equiv
    return last | {"tests": MODULES[last["module"]][1], "equivalent": n_equiv,
                   "killed": n_killed, "survived": len(left),
                   "score": round(n_killed / scored, 4) if scored else None,
                   "seconds": round(seconds), "date": dt.date.today().isoformat()}


def _statuses(work: Path) -> dict[str, str]:
    """mutmut's status of every mutant in ``work`` (``"not checked"`` included)."""
    out = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"],
                         cwd=work, env=_env(work), capture_output=True, text=True,
                         check=True).stdout
    return dict(re.findall(r"^\s*(\S+__mutmut_\d+): (.+)$", out, re.M))


def collect(name: str, seconds: float) -> dict:
    """The counts of the mutants checked so far in ``build/mutation/<name>`` (also of an
    interrupted run: ``--collect``)."""
    work = ROOT / "build" / "mutation" / name
    every = _statuses(work)
    statuses = {m: s for m, s in every.items() if s != "not checked"}
    equiv = equivalents()
    survivors = sorted(m for m, s in statuses.items() if s not in KILLED and m not in equiv)
    (work / "survivors.txt").write_text("".join(f"{m}: {statuses[m]}\n" for m in survivors))
    n_equiv = sum(m in equiv for m in statuses)
    killed = sum(s in KILLED for m, s in statuses.items() if m not in equiv)
    scored = len(statuses) - n_equiv
    return {"module": name, "source": f"lib/pegexplore/{MODULES[name][0]}",
            "tests": MODULES[name][1], "mutants": len(statuses), "equivalent": n_equiv,
            "killed": killed, "survived": len(survivors),
            "unchecked": len(every) - len(statuses),
            "score": round(killed / scored, 4) if scored else None,
            "seconds": round(seconds), "date": dt.date.today().isoformat()}


def load_results() -> dict[str, dict]:
    return json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}


def save_results(results: dict[str, dict]) -> None:
    tmp = RESULTS.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    tmp.replace(RESULTS)


def scores_table(results: dict[str, dict]) -> str:
    """The table of mutation scores (every module of :data:`MODULES`)."""
    lines = ["| module | test files | mutants | equivalent | killed | survived | score "
             f"(target {TARGET:.0%}) | run time |", "|---|---|---|---|---|---|---|---|"]
    for name, (source, tests) in MODULES.items():
        r = results.get(name)
        if r is None:
            lines.append(f"| `{source}` | {', '.join(tests)} | not run yet | | | | | |")
            continue
        ok = "" if r["score"] is None else (" ok" if r["score"] >= TARGET else " **below**")
        score = "-" if r["score"] is None else f"{r['score']:.0%}{ok}"
        left = r.get("unchecked", 0)
        checked = f"{r['mutants']} of {r['mutants'] + left} (partial)" if left else r["mutants"]
        lines.append(f"| `{source}` | {', '.join(r['tests'])} | {checked} | "
                     f"{r['equivalent']} | {r['killed']} | {r['survived']} | {score} | "
                     f"{r['seconds'] / 60:.0f} min{_workers(r)} ({r['date']}) |")
    return "\n".join(lines) + "\n"


def _workers(r: dict) -> str:
    """", 2 workers" for a run with parallel mutmut workers (its wall time is not one core's)."""
    n = r.get("workers", 1)
    return f", {n} workers" if n > 1 else ""


def scores_markdown(results: dict[str, dict]) -> str:
    """The whole of ``data/mutation.md``: a title, where it comes from, :func:`scores_table`."""
    return ("# Mutation scores\n\n*Generated by `tools/mutation.py` (`make mutation`) from "
            "`data/mutation.json`; do not edit. How the score is counted, the equivalent "
            "mutants and what is left: [`docs/testing.md`](../docs/testing.md).*\n\n"
            f"Score = killed / (mutants - equivalent), target {TARGET:.0%} per module; run "
            "times on the shared 2-core machine.\n\n" + scores_table(results))


def write_table(results: dict[str, dict]) -> None:
    """Write ``data/mutation.md`` (:data:`TABLE`) whole, atomically."""
    tmp = TABLE.with_suffix(".md.tmp")
    tmp.write_text(scores_markdown(results))
    tmp.replace(TABLE)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help=f"of {', '.join(MODULES)} (default: all)")
    parser.add_argument("--report", action="store_true",
                        help="only rewrite data/mutation.md from data/mutation.json")
    parser.add_argument("--resume", action="store_true",
                        help="go on with an interrupted run (its recorded time is added)")
    parser.add_argument("--recheck", action="store_true",
                        help="run the last run's survivors again with today's tests")
    parser.add_argument("--collect", type=float, metavar="SECONDS",
                        help="count an interrupted run's checked mutants (its run time)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="mutmut's parallel workers (default 1: the machine is shared)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        print(f"error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        print(f"error: unknown module(s) {', '.join(unknown)}; valid: {', '.join(MODULES)}",
              file=sys.stderr)
        return 2
    results = load_results()
    for name in [] if args.report else (args.modules or list(MODULES)):
        print(f"mutation: {name} ...", flush=True)
        r = (collect(name, args.collect) if args.collect is not None else
             recheck(name, args.jobs) if args.recheck else
             run_module(name, args.resume, args.jobs))
        results = load_results() | {name: r}  # re-read: another module's run may have saved
        save_results(results)
        write_table(results)
        print(f"mutation: {name}: {r['killed']}/{r['mutants'] - r['equivalent']} killed "
              f"({r['equivalent']} equivalent) in {r['seconds']} s", flush=True)
    write_table(results)
    print(scores_table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
