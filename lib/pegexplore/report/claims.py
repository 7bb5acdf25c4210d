"""Every claim C1-C12 with a verdict, from the tables in ``data/``: which can be judged, their
verdicts in claim order, and the rows a notebook ends with."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence

import pandas as pd

from .. import experiments as ex
from ..learner.presets import selection_label
from ..stats.verdicts import Verdict
from ..workbook.session import Workbook
from .claims_fig3 import fig3_claims, v0_tag
from .claims_later import design_claims, fig4_claims, fig5_claims, robot_abort_claims, robot_claims

_SOURCES = (  # claims, table, notebook that writes it
    ("C9, C10 (design ablations)", "fig3_design.csv", "01_ablation"),
    ("C2-C4 (Fig. 4)", "fig4_runs.csv", "02_steering_robustness"),
    ("C5-C8 (Fig. 5)", "fig5_runs.csv", "03_policy_learning"),
    ("C11 (one emulated run)", "robot_log_summary.json", "04_robot_log"),
    ("C11 over seeds per abort threshold", "robot_abort_runs.csv", "04_robot_log"),
)
_V1_SOURCES = (  # v1_figures entry, claims, table, notebook
    ("design", "C9, C10 on v1 (design ablations)", "fig3_design_v1.csv", "01_ablation"),
    ("fig4", "C2-C4 on v1 (Fig. 4)", "fig4_v1_runs.csv", "02_steering_robustness"),
    ("fig5", "C5-C8 on v1 (Fig. 5)", "fig5_v1_runs.csv", "03_policy_learning"),
)


def pending_claims(wb: Workbook) -> list[str]:
    """The claims that cannot be judged yet because the table they need is not written (a
    profile whose later notebooks have not run), one line each; the later figures on v1 once
    Fig. 3 on v1 is written, where the profile's ``v1_figures`` lists them."""
    skip = set() if wb.profile.design_ablations and "A" in wb.profile.tasks else \
        {"fig3_design.csv", "fig3_design_v1.csv"}
    v1 = [(claims, name, nb) for figure, claims, name, nb in _V1_SOURCES
          if figure in wb.profile.v1_figures and (wb.paths.data / "fig3_v1_runs.csv").is_file()]
    return [f"{claims}: `{name}` not written yet (notebook `{nb}`)"
            for claims, name, nb in _SOURCES + tuple(v1)
            if name not in skip and not (wb.paths.data / name).is_file()]


V1_TAG = " (v1 tasks)"
"""The tag of a claim judged on the calibrated v1 tasks (after its task or condition)."""


def fig5_v0_tags(wb: Workbook, fig3: pd.DataFrame) -> str | Callable[[str], str]:
    """The tags of Fig. 5's v0 claims: none while there is no v1 Fig. 5 table (the labels of
    before), else per task Fig. 3's v0 tag (:func:`~.claims_fig3.v0_tag`) and " (v0 tasks)"
    for C6 (both tasks)."""
    if not (wb.paths.data / "fig5_v1_runs.csv").is_file():
        return ""
    return lambda task: v0_tag(fig3, task) if task else " (v0 tasks)"


def _versions(wb: Workbook, fig3: pd.DataFrame,
              tables: dict[str, str]) -> list[tuple[pd.DataFrame, str, str]]:
    """(Fig. 3 table, version, tag) of a later figure's claims, one per version whose table
    is written (``tables``: version -> table name): v1 first (at Fig. 3 v1's configuration,
    :data:`V1_TAG`), then v0, tagged with what steering to the goal solves of task A there
    (:func:`~.claims_fig3.v0_tag`) when v1 is beside it, else untagged (the labels of a
    profile without v1 tables)."""
    data = wb.paths.data
    out = []
    if (data / f"{tables['v1']}.csv").is_file() and (data / "fig3_v1_runs.csv").is_file():
        out.append((wb.read_table("fig3_v1_runs"), "v1", V1_TAG))
    if (data / f"{tables['v0']}.csv").is_file():
        out.append((fig3, "v0", v0_tag(fig3, "A") if out else ""))
    return out


def evaluate_claims(wb: Workbook) -> pd.DataFrame:
    """The verdict of every claim whose tables are in ``data/`` (no run is started; Fig. 3's
    table is required, the claims of missing later tables are left out: see
    :func:`pending_claims`)."""
    data = wb.paths.data
    fig3 = wb.fig3_runs()
    labels = {m: selection_label(m) for m in ex.PAPER_METHODS}
    labels_v1 = {m: selection_label(m, "v1") for m in ex.PAPER_METHODS}  # v0's until v1's
    if (data / "fig3_v1_runs.csv").is_file():  # v1 first (the headline), v0 beside it
        verdicts = (fig3_claims(wb.read_table("fig3_v1_runs"), labels_v1, V1_TAG)
                    + fig3_claims(fig3, labels, lambda task: v0_tag(fig3, task)))
    else:
        verdicts = fig3_claims(fig3, labels)
    for table3, version, tag in _versions(wb, fig3, ex.DESIGN_TABLES):
        verdicts += design_claims(table3, wb.read_table(ex.DESIGN_TABLES[version]), tag)
    for table3, version, tag in _versions(wb, fig3, ex.FIG4_TABLES):
        verdicts += fig4_claims(ex.read_fig4(wb, version), table3,
                                 labels_v1 if version == "v1" else labels, tag)
    if (data / "fig5_v1_runs.csv").is_file():  # v1 first, v0 beside it (tagged as Fig. 3's)
        verdicts += fig5_claims(wb.read_table("fig5_v1_runs"), V1_TAG)
    if (data / "fig5_runs.csv").is_file():
        verdicts += fig5_claims(wb.read_table("fig5_runs"), fig5_v0_tags(wb, fig3))
    verdicts += robot_verdicts(wb)
    order = {f"C{i}": i for i in range(1, 13)}
    verdicts.sort(key=lambda v: order.get(v.claim.split()[0], 99))
    return pd.DataFrame([{**v.to_row(), "_verdict": v} for v in verdicts])


def robot_verdicts(wb: Workbook) -> list[Verdict]:
    """C11 on the robot's tables: on the v1 tasks first where their tables are written
    (``*_v1``), then v0's (tagged "v0 tasks" beside v1's, untagged alone)."""
    data, out = wb.paths.data, []
    v1 = (data / "robot_log_summary_v1.json").is_file() or \
        (data / f"{ex.ROBOT_TABLES['v1']}.csv").is_file()
    for version in ("v1", "v0") if v1 else ("v0",):
        tag = version if v1 else ""
        summary = data / ex.robot_output("robot_log_summary.json", version)
        if summary.is_file():
            out += robot_claims(json.loads(summary.read_text()), tag)
        if (data / f"{ex.ROBOT_TABLES[version]}.csv").is_file():
            out += robot_abort_claims(wb.read_table(ex.ROBOT_TABLES[version]), tag)
    return out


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
    out = out.reindex(columns=table.columns)  # the same columns, judged or not
    gaps = [c for c in out.columns if out[c].isna().any()]  # "": not judged
    return (out.astype({c: object for c in gaps if not pd.api.types.is_string_dtype(out[c])})
            .fillna({c: "" for c in gaps}))
