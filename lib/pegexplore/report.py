"""The replication report: every claim C1-C12 (REPLICATION_SPEC §6) with a verdict.

Each claim is turned into an effect over seeds with a direction and a threshold fixed here,
before any result is looked at; :func:`pegexplore.stats.verdict` then applies one rule (its
module docstring): supported if the whole 95% bootstrap CI is on the claimed side of the
threshold, not supported if it is wholly on the other side, inconclusive otherwise.

Margins of the "does not hurt" / "no improvement" claims: ``MARGIN`` (10%) of the reference
condition's mean. Fig. 3's best configurations are chosen on the same seeds that the claims
are judged on (as the paper does); the report says so.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import experiments as ex
from .presets import selection_label
from .screening import NO_HEALTHY
from .stats import Verdict, decide, verdict, verdict_table
from .workbook import Workbook

__all__ = ["HEALTH_MARKERS", "MARGIN", "VERDICT_RULE", "collapse_table", "evaluate_claims",
           "figure_index", "health_block", "pending_claims", "replace_block",
           "screening_markdown", "update_readme_health", "verdicts_for", "write_figure_index",
           "write_report"]

MARGIN = 0.10
"""Relative margin for claims of no harm (C2, C3) or no gain (C10)."""

VERDICT_RULE = f"""**Verdict rule (fixed before the runs).** Each claim is an effect over seeds
(a mean, or a difference of means between conditions) with a claimed direction and a threshold:
0 for "better than" / "worse than", and a margin of {MARGIN:.0%} of the reference mean for
"does not hurt" (effect > -margin) and "does not improve" (effect < +margin). With the 95% BCa
bootstrap confidence interval of the effect (seeds resampled independently per group):
**supported** if the whole interval lies on the claimed side of the threshold, **not supported**
if it lies wholly on the other side, **inconclusive** otherwise. Caveat shared with the paper:
Fig. 3's best configuration of each method is chosen on the same seeds the claims are judged on.
"""


def _succ(df: pd.DataFrame) -> np.ndarray:
    return df["successes"].to_numpy(np.float64)


def _views(fig3: pd.DataFrame, task: str) -> list[tuple[str, str]]:
    """(learner preset, label tag) of the C1/C12 rows of ``task``: the selected
    configurations labelled as before plus the literal ones "(literal equations)" when the
    task has selected rows; the literal ones alone otherwise (tagged only when another task
    has selected rows, so today's committed table keeps its labels)."""
    lit = " (literal equations)"
    if ex.has_selected(fig3, task):
        return [(ex.SELECTED, ""), (ex.LITERAL, lit)]
    return [(ex.LITERAL, lit if ex.has_selected(fig3) else "")]


def _label_detail(v: Verdict, preset: str, methods: tuple[str, ...],
                  labels: dict[str, str]) -> Verdict:
    """Add the selection labels of ``methods`` to a selected-view verdict's detail (a method
    with no healthy configuration is judged on its literal learner, and says so)."""
    if preset != ex.SELECTED:
        return v
    notes = [f"{m}: {labels[m]} (literal learner)" for m in methods
             if labels.get(m) == NO_HEALTHY]
    return dataclasses.replace(v, detail=v.detail + "".join(f"; {n}" for n in notes)) \
        if notes else v


def _fig3_claims(fig3: pd.DataFrame, labels: dict[str, str] | None = None) -> list[Verdict]:
    """C1 and C12 per task, on the selected configurations where the table has them
    (:func:`_views`); ``labels``: method -> selection label (:mod:`pegexplore.presets`)."""
    labels = labels or {}
    out = []
    for col, claim in (("successes", "C1 task {task}{tag}: ours > {base} (successful "
                        "episodes)"),
                       ("hole_focus", "C12 task {task}{tag}: ours visits near the holes more "
                        "than {base} (share of visited states)")):
        for task in sorted(fig3.task.unique()):
            for preset, tag in _views(fig3, task):
                ours = ex.best_runs(fig3, task, "ours", preset)[col].to_numpy(np.float64)
                for base in ("qnet", "ucb-greedy"):
                    if base not in set(fig3[fig3.task == task].method):
                        continue
                    other = ex.best_runs(fig3, task, base, preset)[col].to_numpy(np.float64)
                    v = verdict(claim.format(task=task, tag=tag, base=base), ours, other,
                                direction="greater", threshold=0.0)
                    out.append(_label_detail(v, preset, ("ours", base), labels))
    return out


def _fig4_claims(fig4: pd.DataFrame, fig3: pd.DataFrame) -> list[Verdict]:
    ref = _succ(fig4[fig4.condition == "undisturbed"])
    margin = MARGIN * float(ref.mean())
    base = ex.best_baseline(fig3)
    base_succ = _succ(ex.best_runs(fig3, "A", base))
    out = []
    conds = [c for c in fig4.condition.unique() if c != "undisturbed"]
    for c in conds:
        x = _succ(fig4[fig4.condition == c])
        if c.startswith("normal"):
            out.append(verdict(f"C2 {c} does not hurt (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
    for c in conds:
        x = _succ(fig4[fig4.condition == c])
        deg = re.match(r"([\d.]+) deg (\dD)", c)
        if deg and deg.group(2) == "1D" and float(deg.group(1)) <= 10:
            out.append(verdict(f"C3 {c} is tolerated (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
        elif deg:
            out.append(verdict(f"C3 {c} lowers performance (vs undisturbed)", x, ref,
                               direction="less", threshold=0.0))
    for c in conds:
        if c == "30 deg 3D":
            continue
        x = _succ(fig4[fig4.condition == c])
        v = verdict(f"C4 {c} beats the best baseline ({base})", x, base_succ,
                    direction="greater", threshold=0.0)
        if ex.has_selected(fig3, "A"):
            v = dataclasses.replace(v, detail=v.detail + "; literal learner (ours' and the "
                                    "baseline's): Fig. 4 is not rerun with the selected ones "
                                    "yet")
        out.append(v)
    return out


def _design_claims(fig3: pd.DataFrame, design: pd.DataFrame) -> list[Verdict]:
    if design is None or design.empty:
        return []
    ref = _succ(ex.best_runs(fig3, "A", "ours"))
    out = []
    same = design[design.sweep == "c9-bhat-same"]
    if len(same):
        out.append(verdict("C9 bhat = b lowers performance (task A)", _succ(same), ref,
                           direction="less", threshold=0.0))
    for name, g in design[design.sweep.str.startswith("c10")].groupby("sweep"):
        n = name.rsplit("-", 1)[-1]
        out.append(verdict(f"C10 {n} sampled actions do not improve on 100 (task A)", _succ(g),
                           ref, direction="less", threshold=MARGIN * float(ref.mean())))
    return out


def _auc(runs: pd.DataFrame, horizon: int) -> np.ndarray:
    return np.array([ex.success_auc(r, horizon) for _, r in runs.iterrows()])


def _fig5_claims(fig5: pd.DataFrame) -> list[Verdict]:
    out: list[Verdict] = []
    best_scratch: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for task in sorted(fig5.task.unique()):
        sel = fig5[fig5.task == task]
        h = ex.fig5_horizon(fig5, task)
        fd = _auc(sel[sel.variant == "ddpgfd"], h)
        scratch = {v: _auc(g, h) for v, g in sel.groupby("variant")
                   if v.startswith("scratch")}
        for v, s in scratch.items():
            out.append(verdict(f"C5 task {task}: DDPGfD learns faster than DDPG {v[8:]} "
                               f"(success AUC over {h} episodes)", fd, s, direction="greater"))
        if scratch:
            best = max(scratch, key=lambda v: scratch[v].mean())
            best_scratch[task] = (fd, scratch[best])
            nos = sel[sel.variant == "ddpgfd no-success"]
            if len(nos):
                out.append(verdict(f"C7 task {task}: data without successes still beats DDPG "
                                   f"{best[8:]} (success AUC)", _auc(nos, h), scratch[best],
                                   direction="greater"))
        bc = sel[sel.variant == "bc"]
        if len(bc):
            out.append(verdict(f"C8 task {task}: behaviour cloning fails (final success rate "
                               "< 0.1)", bc["final_success_rate"].to_numpy(np.float64),
                               direction="less", threshold=0.1))
    if {"A", "B"} <= set(best_scratch):
        (fa, sa), (fb, sb) = best_scratch["A"], best_scratch["B"]
        out.append(verdict("C6 the gain of DDPGfD over the best DDPG is larger on B than A",
                           fb, sb, fa, sa, weights=(1.0, -1.0, -1.0, 1.0), direction="greater"))
    return out


def _robot_claims(summary: dict[str, Any]) -> list[Verdict]:
    steps = summary.get("steps_to_success")
    value = float(steps) if steps is not None else float("inf")
    label = "emulated" if summary.get("source") == "emulated" else summary.get("source", "")
    outcome = (decide(value, value, "less", float(ex.ROBOT_STEPS)) if steps is not None
               else "not supported")
    detail = (f"one {label} run; steps counted over all episodes incl. aborted actions and the "
              f"2 random episodes; {summary.get('steps')} steps logged")
    return [Verdict(f"C11 ({label}) both pegs in within {ex.ROBOT_STEPS} steps", outcome,
                    value, value, value, (1,), detail)]


def _robot_abort_claims(runs: pd.DataFrame) -> list[Verdict]:
    """C11 over seeds, per abort threshold: the share of emulated runs with both pegs in
    within 1200 steps exceeds one half (the median run does it)."""
    out = []
    for scale, g in runs.groupby("abort_scale"):
        within = (ex.first_success_steps(g) <= ex.ROBOT_STEPS).astype(np.float64)
        force = float(g["force_threshold_n"].iloc[0])
        name = f"abort at {force:g} N" + (" = default" if scale == 1.0 else "")
        out.append(verdict(f"C11 (emulated, {name}) most seeds have both pegs in within "
                           f"{ex.ROBOT_STEPS} steps (share of seeds)", within,
                           direction="greater", threshold=0.5))
    return out


_SOURCES = (  # claims, table, notebook that writes it
    ("C9, C10 (design ablations)", "fig3_design.csv", "01_ablation"),
    ("C2-C4 (Fig. 4)", "fig4_runs.csv", "02_steering_robustness"),
    ("C5-C8 (Fig. 5)", "fig5_runs.csv", "03_policy_learning"),
    ("C11 (one emulated run)", "robot_log_summary.json", "04_robot_log"),
    ("C11 over seeds per abort threshold", "robot_abort_runs.csv", "04_robot_log"),
)


def pending_claims(wb: Workbook) -> list[str]:
    """The claims that cannot be judged yet because the table they need is not written (a
    profile whose later notebooks have not run), one line each."""
    skip = set() if wb.profile.design_ablations and "A" in wb.profile.tasks else \
        {"fig3_design.csv"}
    return [f"{claims}: `{name}` not written yet (notebook `{nb}`)"
            for claims, name, nb in _SOURCES
            if name not in skip and not (wb.paths.data / name).is_file()]


def evaluate_claims(wb: Workbook) -> pd.DataFrame:
    """The verdict of every claim whose tables are in ``data/`` (no run is started; Fig. 3's
    table is required, the claims of missing later tables are left out: see
    :func:`pending_claims`)."""
    data = wb.paths.data
    fig3 = wb.fig3_runs()
    verdicts = _fig3_claims(fig3, {m: selection_label(m) for m in ex.PAPER_METHODS})
    if (data / "fig3_design.csv").is_file():
        verdicts += _design_claims(fig3, wb.read_table("fig3_design"))
    if (data / "fig4_runs.csv").is_file():
        verdicts += _fig4_claims(ex.read_fig4(wb), fig3)
    if (data / "fig5_runs.csv").is_file():
        verdicts += _fig5_claims(wb.read_table("fig5_runs"))
    if (data / "robot_log_summary.json").is_file():
        verdicts += _robot_claims(json.loads((data / "robot_log_summary.json").read_text()))
    if (data / "robot_abort_runs.csv").is_file():
        verdicts += _robot_abort_claims(wb.read_table("robot_abort_runs"))
    order = {f"C{i}": i for i in range(1, 13)}
    verdicts.sort(key=lambda v: order.get(v.claim.split()[0], 99))
    return pd.DataFrame([{**v.to_row(), "_verdict": v} for v in verdicts])


def verdicts_for(wb: Workbook, claims: Sequence[str]) -> pd.DataFrame:
    """The verdicts of the claims ``claims`` (ids such as ``"C1"``), as :func:`evaluate_claims`
    computes them from ``wb``'s tables: one row per verdict (claim, verdict, effect, 95% CI,
    n, detail), in claim order; an id with no verdict yet (its table is not written) gets
    one row saying so. What each notebook ends with."""
    ids = list(dict.fromkeys(claims))
    table = evaluate_claims(wb).drop(columns="_verdict")
    first = table["claim"].str.split().str[0]
    rows = [table[first == c] for c in ids]
    missing = [c for c, r in zip(ids, rows, strict=True) if r.empty]
    pending = pd.DataFrame([{"claim": c, "verdict": "not yet judged",
                             "detail": "the table it is judged on is not written yet"}
                            for c in missing])
    out = pd.concat([r for r in rows if not r.empty] + [pending], ignore_index=True)
    return out.fillna("")


def write_report(wb: Workbook, claims: pd.DataFrame, notebook: str) -> str:
    """Write ``figures/replication_report.md`` (and, for the default profile, the README's
    claims table between its markers); return the markdown. Claims whose tables are missing
    are listed under "Not yet judged"."""
    table = verdict_table(list(claims["_verdict"]))
    pending = pending_claims(wb)
    if pending:
        table += ("\n**Not yet judged** (the profile's runs for them are not made yet):\n\n" +
                  "".join(f"- {line}\n" for line in pending))
    counts = claims["verdict"].value_counts().to_dict()
    head = (f"# Replication report ({wb.profile.name} profile)\n\n"
            f"{len(claims)} verdicts: " + ", ".join(f"{k} {v}" for k, v in counts.items()) +
            (f"; {len(pending)} groups of claims not yet judged" if pending else "") +
            "\n\n" + VERDICT_RULE + "\n")
    md = head + table
    wb.write_text("replication_report.md", md)
    wb.record("replication_report", notebook, None)
    if wb.profile.name == "default":
        _update_readme(wb, table)
    return md


def _update_readme(wb: Workbook, table: str) -> None:
    from .io import atomic_write_text
    from .paths import ROOT

    readme = ROOT / "README.md"
    text = readme.read_text()
    start, end = "<!-- claims:start -->", "<!-- claims:end -->"
    if start in text and end in text:
        pre, rest = text.split(start, 1)
        _, post = rest.split(end, 1)
        atomic_write_text(readme, f"{pre}{start}\n{table}{end}{post}")


# ---- the figure index ------------------------------------------------------------------------
INDEX_NAME = "README.md"
"""The figure index's file name in each profile's figures folder."""

THUMB_WIDTH = 360
"""Thumbnail width in the index, in pixels."""


def _link(target: Path, start: Path, text: str) -> str:
    """A markdown link from the folder ``start`` to ``target`` (relative, POSIX)."""
    return f"[{text}]({Path(os.path.relpath(target, start)).as_posix()})"


def _seeds_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds)) if seeds else ""


def _provenance(entry: dict[str, Any] | None) -> list[str]:
    """The manifest's record of a figure as index lines: commit, runs, their config hashes."""
    if not entry:
        return ["- provenance: not recorded in `manifest.json`"]
    hashes = list(entry.get("config_hashes", []))
    c = str(entry.get("commit", ""))
    commit = f"recorded by commit `{c[:12]}{'+dirty' if c.endswith('+dirty') else ''}`" \
        if c else ""
    if not hashes:
        return [f"- provenance: {commit or 'no commit recorded'} (no sweep behind it)"]
    parts = [f"{len(hashes)} runs"]
    if entry.get("seeds"):
        parts.append(_seeds_text(list(entry["seeds"])))
    if entry.get("runs_wall_s") is not None:
        parts.append(f"{float(entry['runs_wall_s']):,.0f} core-seconds of runs")
    lines = ["- runs: " + ", ".join(parts) + (f"; {commit}" if commit else "")]
    if hashes:
        lines += ["", "  <details><summary>config hashes (run directories "
                  "<code>data/runs/&lt;kind&gt;-&lt;hash&gt;/</code>)</summary>", "",
                  "  " + " ".join(f"`{h}`" for h in hashes), "", "  </details>"]
    return lines


def figure_index(wb: Workbook) -> str:
    """The figure index of ``wb``'s profile as markdown (see :func:`write_figure_index`)."""
    from .figures import FIGURES, claims_line
    from .paths import ROOT

    figs, data = wb.paths.figures, wb.paths.data
    manifest_path = figs / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    name = wb.profile.name
    verdicts = figs / "replication_report.md"
    verdicts_ref = _link(verdicts, figs, verdicts.name) if verdicts.is_file() else \
        f"`{verdicts.name}` (not written yet)"
    out = [f"# Figures ({name} profile)", "",
           "Every figure of this folder: what to look at, which claims it judges, the notebook "
           "that draws it, the tables it is drawn from and the runs behind it (config hashes "
           "from `manifest.json`). Written by `notebooks/05_replication_report.ipynb` "
           "(`pegexplore.report.write_figure_index`) from the figure registry "
           f"`lib/pegexplore/figures.py`; the verdicts are in {verdicts_ref}. "
           f"Executed notebooks, as HTML: `build/{name}/html/` after `make figures"
           f"{'' if name == 'default' else ' PROFILE=' + name}`.", ""]
    missing = []
    for fig in FIGURES:
        if not fig.drawn_for(name):
            continue
        thumb = figs / fig.files()[0]
        if not thumb.is_file():
            missing.append(fig)
            continue
        rel = thumb.name
        files = " · ".join(_link(figs / f, figs, f.rsplit(".", 1)[1]) for f in fig.files()
                           if (figs / f).is_file())
        out += [f"## {fig.title}", "",
                f'<a href="{rel}"><img src="{rel}" width="{THUMB_WIDTH}" alt="{fig.stem}"></a>',
                "", f"{fig.caption}  ", claims_line(fig), ""]
        if fig.notebook:
            nb = ROOT / "notebooks" / f"{fig.notebook}.ipynb"
            out.append(f"- notebook: {_link(nb, figs, f'notebooks/{fig.notebook}.ipynb')} "
                       f"(`{fig.plot}`)")
        else:
            out.append(f"- drawn by `{fig.made_by}` (`{fig.plot}`)")
        tables = [(_link(data / t, figs, t) if (data / t).is_file() else f"`{t}` (not written "
                   "yet)") for t in fig.tables]
        out.append("- tables: " + (", ".join(tables) if tables else "none (drawn from a fresh "
                                   "run, not from a table)"))
        out.append(f"- files: {files}")
        if fig.notebook:
            out += _provenance(manifest.get(fig.stem))
        out.append("")
    if missing:
        out += ["## Not drawn yet", ""] + \
            [f"- {f.title} (`{f.stem}`, notebook `{f.notebook or f.made_by}`)" for f in missing]
        out.append("")
    return "\n".join(out)


def write_figure_index(wb: Workbook) -> Path:
    """Write ``figures/README.md`` (``figures/<profile>/README.md``): every figure of the
    profile as a thumbnail link with its two-line caption (what to look at; which claims it
    judges), its notebook, its tables and its runs' config hashes from the manifest, so a
    reader goes from a picture to the runs behind it. Deterministic: the same figures,
    tables and manifest give the same bytes."""
    return wb.write_text(INDEX_NAME, figure_index(wb))


# ---- the README's "Why ours collapsed, and what changes it" (issue 10) --------------------------
HEALTH_MARKERS = ("<!-- health:start -->", "<!-- health:end -->")
"""The README block :func:`update_readme_health` regenerates."""
COLLAPSE_EPISODES = (20, 40, 60, 80, 100)
"""Episodes (done) of :func:`collapse_table`'s rows (issue 10's first table)."""


def _md(df: pd.DataFrame) -> str:
    """A DataFrame as a GitHub markdown table (strings as they are, floats to 3 digits)."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "NaN" if not np.isfinite(v) else f"{v:.3g}"
        return str(v).replace("|", "\\|")
    lines = ["| " + " | ".join(map(str, df.columns)) + " |",
             "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def collapse_table(runs: pd.DataFrame, method: str = "ours",
                   episodes: tuple[int, ...] | None = None) -> pd.DataFrame:
    """Issue 10's first table from the literal runs of ``method`` (``changes == 0`` of the
    screening's table) and their ``health_series``: per episode (done), the mean successes so
    far and the medians over seeds of dead heads, max_a mean range (``mean_range``) and
    kappa * spread at the UCB's argmax (``ucb_spread``). ``episodes``: default
    :data:`COLLAPSE_EPISODES`, or every probed episode when the runs reach none of them (the
    smoke profile's)."""
    from .screening import series_matrix

    rows = runs[(runs.method == method) & (runs["changes"] == 0)]
    out = []
    cols = {}
    for m in ("dead_heads", "mean_range", "ucb_spread", "ucb_range"):
        x, v = series_matrix(rows, m)
        cols[m] = dict(zip(x.tolist(), v.T, strict=True)) if x.size else {}
    if episodes is None:
        episodes = tuple(e for e in COLLAPSE_EPISODES if e in cols["dead_heads"]) or \
            tuple(cols["dead_heads"])
    for e in episodes:
        if e not in cols["dead_heads"]:
            continue
        so_far = [str(s)[:e].count("1") for s in rows["success"]]
        out.append({"episode": e, "seeds": len(rows),
                    "successes so far (mean)": float(np.mean(so_far)),
                    **{label: float(np.nanmedian(cols[m][e])) if e in cols[m] else np.nan
                       for m, label in (("dead_heads", "dead heads (median)"),
                                        ("mean_range", "max_a mean range (median)"),
                                        ("ucb_spread", "kappa * spread at argmax (median)"),
                                        ("ucb_range", "UCB range (median)"))}})
    return pd.DataFrame(out)


def screening_markdown(runs: pd.DataFrame) -> str:
    """The screening's per-configuration table and each method's selection as markdown."""
    from .screening import screening_table, select_configs

    table = screening_table(runs)
    sel = select_configs(runs)

    def point(p: str) -> str:
        d = json.loads(p) if p else {}
        return ", ".join(f"{k.removeprefix('learner.')}={v}" for k, v in d.items()) or "-"

    per = pd.DataFrame({
        "method": table["method"], "configuration": [point(p) for p in table["point"]],
        "seeds": table["seeds"],
        "successes (mean ± s.e.)": [f"{m:.1f} ± {e:.1f}" if np.isfinite(e) else f"{m:.1f}"
                                    for m, e in zip(table["mean_successes"], table["sem"],
                                                    strict=True)],
        "dead heads": table["dead_heads"], "UCB range": table["ucb_range"],
        "novelty ratio": table["novelty_ratio"],
        "healthy": ["yes" if h else "no" for h in table["healthy"]]})
    chosen = pd.DataFrame({
        "method": sel["method"], "selected configuration": [point(p) for p in sel["point"]],
        "selection": sel["selection"], "successes (mean)": sel["mean_successes"]})
    return ("Per configuration (medians over seeds of the per-run medians after the random "
            "episodes):\n\n" + _md(per) + "\nSelection:\n\n" + _md(chosen))


def health_block(runs: pd.DataFrame, source: str = "data/screening_runs.csv") -> str:
    """The README's generated block: issue 10's collapse table reproduced from the literal
    ``ours`` runs of the screening, then the screening's table and selection."""
    seeds = ", ".join(str(s) for s in sorted(runs["seed"].unique()))
    return (f"*Generated by `pegexplore.report.health_block` from `{source}` ({len(runs)} "
            f"runs; seeds {seeds}); do not edit.*\n\n"
            "Literal `ours` (the paper's equations) over its episodes:\n\n" +
            _md(collapse_table(runs)) + "\n" + screening_markdown(runs))


def replace_block(text: str, markers: tuple[str, str], block: str) -> str:
    """``text`` with what lies between the two markers replaced by ``block`` (unchanged when
    a marker is missing)."""
    start, end = markers
    if start not in text or end not in text:
        return text
    pre, rest = text.split(start, 1)
    _, post = rest.split(end, 1)
    return f"{pre}{start}\n{block}{end}{post}"


def update_readme_health(wb: Workbook) -> str | None:
    """For the default profile, regenerate the README's health block from
    ``data/screening_runs.csv``; the block's markdown (None without the table)."""
    from .io import atomic_write_text
    from .paths import ROOT

    path = wb.paths.data / "screening_runs.csv"
    if not path.is_file():
        return None
    block = health_block(wb.read_table("screening_runs"))
    if wb.profile.name == "default":
        readme = ROOT / "README.md"
        text = readme.read_text()
        new = replace_block(text, HEALTH_MARKERS, block)
        if new != text:
            atomic_write_text(readme, new)
    return block
