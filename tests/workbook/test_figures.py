"""The figure registry and the figure index (figures/README.md) written from it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from pegexplore.paths import ROOT, for_profile
from pegexplore.report.index_md import INDEX_NAME, figure_index, write_figure_index
from pegexplore.workbook.figures import FIGURES, by_stem, claims_line
from pegexplore.workbook.profiles import PROFILE_NAMES
from pegexplore.workbook.session import Workbook

LINK = re.compile(r"\]\(([^)\s]+)\)|(?:href|src)=\"([^\"]+)\"")


def _saved_stems() -> set[str]:
    """The stems the notebooks save (wb.save_figure / wb.save_gif calls)."""
    stems = set()
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        for cell in json.loads(nb.read_text())["cells"]:
            src = "".join(cell["source"])
            stems |= set(re.findall(r"save_(?:figure|gif)\([^,]+,\s*\"([\w-]+)\"", src))
    return stems


def test_registry_declares_every_figure_once() -> None:
    stems = [f.stem for f in FIGURES]
    assert len(stems) == len(set(stems))
    assert _saved_stems() <= set(stems), "a notebook saves a figure the registry lacks"
    for fig in FIGURES:
        if fig.notebook:
            assert (ROOT / "notebooks" / f"{fig.notebook}.ipynb").is_file(), fig.stem
        else:
            assert fig.made_by, f"{fig.stem}: no notebook and no make target"
        assert fig.caption and "\n" not in fig.caption and "\n" not in claims_line(fig)
        assert all(re.fullmatch(r"C\d+", c) for c in fig.claims), fig.stem
    assert by_stem()["fig5_policy_learning"].tables == ("fig5_runs.csv", "fig5_demos.csv")


def test_redrawn_figures_are_declared_with_their_tables(tmp_path) -> None:
    """Every figure ``redraw`` draws is in the registry, which names a table."""
    from pegexplore.experiments.redraw import redraw

    wb = Workbook.open("smoke", root=tmp_path)
    for name in ("fig3_runs", "fig5_runs", "fig5_demos"):
        assert not (wb.paths.data / f"{name}.csv").exists()
    assert redraw(wb, tour=False) == {}
    for stem in ("fig3_ablation", "fig4_steering", "fig5_policy_learning", "robot_log",
                 "robot_abort_sensitivity"):
        assert by_stem()[stem].tables, stem


def _committed_profiles() -> list[str]:
    return [p for p in PROFILE_NAMES if p != "smoke" and
            (for_profile(p, ROOT).figures / "manifest.json").is_file()]


def _links(md: str) -> list[str]:
    return [a or b for a, b in LINK.findall(md)]


@pytest.mark.parametrize("profile", _committed_profiles())
def test_committed_figure_index_is_current_and_its_links_resolve(profile) -> None:
    """figures/README.md (figures/<profile>/README.md) exists, regenerating it gives the
    committed bytes, every figure file of the folder is in it and every link resolves."""
    wb = Workbook.open(profile)
    path = wb.paths.figures / INDEX_NAME
    assert path.is_file(), f"{path} is missing: run notebooks/05_replication_report.ipynb"
    text = path.read_text()
    assert figure_index(wb) == text, f"{path} is stale: rerun the report notebook"
    links = _links(text)
    assert links
    for target in links:
        assert not re.match(r"[a-z]+://", target), target
        assert (path.parent / target).exists(), f"{path}: broken link {target}"
    known = {f for fig in FIGURES if fig.drawn_for(profile) for f in fig.files()}
    on_disk = {p.name for p in wb.paths.figures.iterdir()
               if p.suffix in {".png", ".pdf", ".gif"}}
    assert on_disk <= known, f"figures not in the registry: {sorted(on_disk - known)}"
    for name in on_disk:
        assert name in links, f"{name} is not linked from {path}"


def test_index_links_only_what_exists(tmp_path) -> None:
    """A profile with one figure and one of its tables: that figure is linked with its runs'
    hashes, the missing table and the undrawn figures are named without links."""
    wb = Workbook.open("smoke", root=tmp_path)
    figs = wb.paths.figures
    (figs / "fig4_steering.png").write_bytes(b"png")
    (wb.paths.data / "fig4_runs.csv").write_text("hash\n")
    (figs / "manifest.json").write_text(json.dumps({"fig4_steering": {
        "notebook": "notebooks/02_steering_robustness.ipynb", "commit": "abc", "seeds": [0, 1],
        "config_hashes": ["h1", "h2"], "runs_wall_s": 12.0}}))
    md = figure_index(wb)
    for target in _links(md):
        if "notebooks/" not in target:  # the notebooks are the checkout's, not tmp_path's
            assert (figs / target).exists(), target
    assert "`fig3_runs.csv` (not written yet)" in md
    assert "`h1` `h2`" in md and "2 runs, seeds 0, 1" in md
    assert "## Not drawn yet" in md and "`fig3_ablation`" in md
    assert "fig3_ablation.png" not in _links(md)
    out = write_figure_index(wb)
    assert out == figs / "README.md" and out.read_text() == md


def _makefile_rules() -> dict[str, tuple[set[str], set[str]]]:
    """Notebook -> (the files its Makefile rule makes, its prerequisites), with ``$(FIG)/``
    and ``$(DAT)/`` dropped (the Makefile's variables ``TOUR``, ``FIG3``, ..., expanded)."""
    text = (ROOT / "Makefile").read_text().replace("\\\n", " ")
    # a profile's v1 outputs, $(call v1,FIGURE,OUTPUTS), count as the rule's outputs
    text = re.sub(r"\$\(call v1,[a-z0-9]+,((?:[^()]|\$\([A-Z]+\))*)\)", r"\1", text)
    variables = dict(re.findall(r"^([A-Z0-9_]+) :=(.*)$", text, flags=re.M))

    def expand(words: str) -> set[str]:
        out: set[str] = set()
        for w in words.split():
            m = re.fullmatch(r"\$\(([A-Z0-9_]+)\)", w)
            if m and m.group(1) in variables and m.group(1) not in ("FIG", "DAT", "DEPS"):
                out |= expand(variables[m.group(1)])
            elif w.startswith(("$(FIG)/", "$(DAT)/")):
                out.add(w.split("/", 1)[1])
            elif w.startswith("notebooks/"):
                out.add(w)
        return out

    rules = {}
    for targets, prereqs in re.findall(r"^(\$\([A-Z0-9_]+\)) &:(.*)$", text, flags=re.M):
        deps = expand(prereqs)
        (nb,) = [d for d in deps if d.startswith("notebooks/")]
        rules[Path(nb).stem] = (expand(targets), deps - {nb})
    return rules


def test_registry_matches_the_makefile_targets() -> None:
    """Each notebook's Makefile rule names each of the registry's figures of that notebook
    (its thumbnail at least) and no figure file the registry lacks; every table a figure is
    drawn from is made by a rule or is a rule's prerequisite (``fig5_demos.csv``: written by
    03 beside ``fig5_runs.csv``, not a target)."""
    rules = _makefile_rules()
    notebooks = {f.notebook for f in FIGURES if f.notebook}
    assert notebooks <= set(rules), notebooks - set(rules)
    made = set().union(*(targets | deps for targets, deps in rules.values()))
    for nb in notebooks:
        targets, _ = rules[nb]
        mine = [f for f in FIGURES if f.notebook == nb]
        named = {t for t in targets if t.rsplit(".", 1)[-1] in ("png", "pdf", "gif")}
        assert {f.files()[0] for f in mine} <= named, nb
        assert named <= {name for f in mine for name in f.files()}, nb
    for fig in FIGURES:
        if fig.notebook:
            missing = set(fig.tables) - made - {"fig5_demos.csv"}
            assert not missing, f"{fig.stem}: {missing} made by no Makefile rule"
        else:
            assert re.search(rf"^{fig.made_by.split()[-1]}:", (ROOT / "Makefile").read_text(),
                             flags=re.M), fig.stem


def test_every_plot_function_resolves() -> None:
    from pegexplore.experiments.redraw import TOUR, plot_arguments
    from pegexplore.workbook.figures import plot_function

    wb = Workbook.open("smoke")
    for fig in FIGURES:
        assert callable(plot_function(fig)), fig.stem
    table_backed = {f.stem for f in FIGURES if f.notebook and f.tables}
    assert set(plot_arguments(wb)) == table_backed
    assert {f.stem for f in FIGURES if f.notebook and not f.tables} == {"tour_tasks"}
    assert {f.stem for f in FIGURES if f.notebook == "00_tour"} == set(TOUR)


@pytest.mark.parametrize("profile", ["default", "quick", "smoke"])
def test_makefile_v1_outputs_follow_the_profiles_v1_figures(profile: str) -> None:
    """A v1 figure's outputs are make targets exactly when the profile's ``v1_figures`` lists
    the figure (else ``make figures`` would rerun a notebook for files it never writes)."""
    import subprocess

    from pegexplore.workbook.profiles import load_profile

    out = subprocess.run(["make", "-pn", "help", f"PROFILE={profile}", "-o", ".venv/.installed"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    variables = dict(re.findall(r"^(FIG3|FIG4) :=(.*)$", out, flags=re.M))
    listed = load_profile(profile).v1_figures
    assert ("fig3_ablation_v1.png" in variables["FIG3"]) == ("fig3" in listed)
    assert ("fig4_steering_v1.png" in variables["FIG4"]) == ("fig4" in listed)
