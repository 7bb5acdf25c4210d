"""The workbook's figures, declared once: what draws each, from which tables, judging which claims.

One :class:`Figure` per figure (showyourwork's rule: a figure names the script that makes it and
the data it depends on). :data:`FIGURES` is the single list; the figure index
(:func:`pegexplore.report.write_figure_index`, ``figures/README.md``) is written from it, and it
is what the redraw check (:mod:`pegexplore.experiments.redraw`), the report and the provenance
(:meth:`pegexplore.workbook.session.Workbook.record`) read as well, so that adding a figure
is one entry here and one rule in the Makefile (``tests/workbook/test_figures.py`` holds the
two together).

A figure's files are ``<figures folder>/<stem>.<format>`` for each of its ``formats``; its
tables are files of the profile's data folder (``data/`` or ``data/<profile>/``); its notebook
(under ``notebooks/``) records it in ``manifest.json`` under its stem.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from typing import Any

__all__ = ["FIGURES", "Figure", "by_stem", "claims_line", "plot_function"]


@dataclasses.dataclass(frozen=True)
class Figure:
    """One figure of the workbook."""

    stem: str
    """File name without extension, and the figure's key in ``manifest.json``."""
    title: str
    """Short title (the index's heading for the figure)."""
    notebook: str
    """The notebook that draws and records it (``notebooks/<notebook>.ipynb``); empty for a
    figure that a ``make`` target draws outside the notebooks (``made_by``)."""
    plot: str
    """The library function that draws it (``module.function`` under ``pegexplore``)."""
    tables: tuple[str, ...]
    """The files of the profile's data folder it is drawn from (empty: drawn from fixed
    inputs alone, no result: the tasks at fixed poses)."""
    caption: str
    """What to look at, in one line."""
    claims: tuple[str, ...] = ()
    """The claims (REPLICATION_SPEC §6: ``C1``..``C12``) this figure shows evidence for."""
    judges: str = ""
    """How the figure bears on ``claims``, in a few words (the caption's second line)."""
    formats: tuple[str, ...] = ("png", "pdf")
    """The files written, by extension; the first is the thumbnail."""
    made_by: str = ""
    """For a figure outside the notebooks: the command that draws it."""
    profiles: tuple[str, ...] = ()
    """The profiles that draw it; empty = every profile."""
    v1_figure: str = ""
    """For a figure on the v1 tasks: its entry of the profile's ``v1_figures``; the index
    names it as not drawn yet only for a profile that lists that entry."""
    on_demand: bool = False
    """Drawn only once its tables exist, made by a study run on its own trigger rather than
    by ``make figures`` (the screening on v1): until then the index does not list it as not
    drawn yet, and the Makefile names its files only when its table is there."""

    def files(self) -> tuple[str, ...]:
        """The figure's file names (``stem.format``), thumbnail first."""
        return tuple(f"{self.stem}.{fmt}" for fmt in self.formats)

    def drawn_for(self, profile: str) -> bool:
        """Whether ``profile`` draws this figure."""
        return not self.profiles or profile in self.profiles


def claims_line(fig: Figure) -> str:
    """The caption's second line: which claims the figure judges, and how."""
    if not fig.claims:
        return "Judges no claim: " + (fig.judges or "an illustration of the method.")
    return f"Judges {', '.join(fig.claims)}: {fig.judges}"


def _screening_v1(stem: str, title: str, caption: str, judges: str) -> Figure:
    """Figure ``stem`` of the screening study on the v1 tasks (``<stem>_v1``, notebook 06),
    drawn on demand from ``screening_v1_runs.csv`` by ``plot_<stem>_v1``."""
    return Figure(stem=f"{stem}_v1", title=title, notebook="06_learner_health",
                  plot=f"experiments.screening_plot.plot_{stem}_v1",
                  tables=("screening_v1_runs.csv",), caption=caption, claims=("C1",),
                  judges=judges, on_demand=True)


FIGURES: tuple[Figure, ...] = (
    Figure(
        stem="tour_tasks", title="The three tasks", notebook="00_tour",
        plot="experiments.plot_tasks", tables=(),
        caption="Task A (rigid pegs), task B (dangling pegs) and the robot scale, each at one "
        "pose: the green object with its two holes, the blue bar with its two pegs.",
        judges="the simulator the claims are judged in (Sec. V).",
    ),
    Figure(
        stem="tour_rollout", title="One exploration episode, animated", notebook="00_tour",
        plot="experiments.tour_frames", tables=("tour_rollout.csv",), formats=("gif",),
        caption="The last episode of an 8-episode run of `ours` on task A, frame by frame: "
        "the bar steered toward the plan's numbered waypoints (the current one orange), then "
        "the greedy UCB policy; the goal is the green x.",
        judges="how exploration moves (Sec. IV).",
    ),
    Figure(
        stem="fig3_ablation", title="Fig. 3: exploration methods", notebook="01_ablation",
        plot="experiments.plot_fig3", tables=("fig3_runs.csv",),
        caption="Cumulative successful episodes per method (mean ± s.e. over seeds, best "
        "learning rate): look at the end of each curve and where the curves part.",
        claims=("C1",),
        judges="ours against Q-net and UCB-greedy on tasks A and B (successful episodes).",
    ),
    Figure(
        stem="fig3_ablation_v1", title="Fig. 3 on the calibrated v1 tasks",
        notebook="01_ablation", plot="experiments.plot_fig3_v1", tables=("fig3_v1_runs.csv",),
        v1_figure="fig3",
        caption="Fig. 3 on the v1 simulator (docs/calibration.md), on which steering to the "
        "goal rarely inserts: cumulative successful episodes per method (mean ± s.e. over "
        "seeds, best learning rate) against the learner-free controls (grey, dashed).",
        claims=("C1",),
        judges="ours against Q-net, UCB-greedy and the goal-steer control on tasks A and B "
        "(successful episodes): the headline.",
    ),
    Figure(
        stem="ucb_landscape", title="The UCB landscape over a full run", notebook="01_ablation",
        plot="experiments.plot_ucb_landscape",
        tables=("landscape_grids.npz",),
        caption="max_a UCB over scaled (x, y) at theta = 0 for ours and qnet (best task-A "
        "configuration, first seed) at the first planned episode, 40% in and the last, with "
        "each episode's plan: is there a peak, and do the waypoints climb it?",
        judges="whether the planner's objective carries information over a run (Sec. IV).",
    ),
    Figure(
        stem="fig4_steering", title="Fig. 4: corrupted steering", notebook="02_steering_robustness",
        plot="experiments.plot_fig4", tables=("fig4_runs.csv", "fig3_runs.csv"),
        caption="Cumulative successful episodes of ours on task A under each steering "
        "perturbation, against the undisturbed band and the best Fig. 3 baseline.",
        claims=("C2", "C3", "C4"),
        judges="each condition against the undisturbed run and the best baseline.",
    ),
    Figure(
        stem="fig4_steering_v1", title="Fig. 4 on the calibrated v1 tasks",
        notebook="02_steering_robustness", plot="experiments.plot_fig4_v1",
        tables=("fig4_v1_runs.csv", "fig3_v1_runs.csv"), v1_figure="fig4",
        caption="Fig. 4 on the v1 simulator (docs/calibration.md): ours at its best task-A "
        "configuration of Fig. 3 on v1 under each steering perturbation, against the "
        "undisturbed band and the best v1 Fig. 3 baseline.",
        claims=("C2", "C3", "C4"),
        judges="each condition against the undisturbed run and the best baseline, on v1.",
    ),
    Figure(
        stem="fig5_policy_learning", title="Fig. 5: DDPG from scratch vs from exploration data",
        notebook="03_policy_learning", plot="experiments.plot_fig5",
        tables=("fig5_runs.csv", "fig5_demos.csv"),
        caption="Ratio of seeds whose DDPG policy succeeds (Wilson 95% band over seeds): top "
        "row, DDPGfD against each noise from scratch over the episodes every variant covers; "
        "below, the episodes beyond (lighter) and env steps.",
        claims=("C5", "C6", "C7", "C8"),
        judges="the area under each top-row curve, in episodes (C5-C7); behaviour cloning's "
        "final ratio (C8).",
    ),
    Figure(
        stem="fig5_policy_learning_v1", title="Fig. 5 on the calibrated v1 tasks",
        notebook="03_policy_learning", plot="experiments.plot_fig5_v1",
        tables=("fig5_v1_runs.csv", "fig5_demos_v1.csv"), v1_figure="fig5",
        caption="Fig. 5 on the v1 simulator (docs/calibration.md), DDPGfD learning from the v1 "
        "Fig. 3 runs: ratio of seeds whose DDPG policy succeeds (Wilson 95% band over seeds), "
        "with stable-baselines3's SAC from scratch as a grey reference line (not in the paper).",
        claims=("C5", "C6", "C7", "C8"), judges="as Fig. 5 (the v1 verdicts lead the report's "
        "C5-C8); the SAC line is judged by no claim.",
    ),
    Figure(
        stem="robot_log", title="The robot experiment (emulated): one run",
        notebook="04_robot_log", plot="experiments.plot_robot_log",
        tables=("robot_log_emulated.csv",),
        caption="One emulated robot run in the robot log's schema: top left, peg-tip "
        "visitation; top right, the peak force and torque of each step against their "
        "thresholds (which guard fired); bottom, each episode's closest approach to insertion.",
        claims=("C11",),
        judges="whether both pegs go in within 1,200 steps (one run).",
    ),
    Figure(
        stem="robot_abort_sensitivity", title="The robot experiment (emulated): abort threshold",
        notebook="04_robot_log", plot="experiments.plot_robot_abort",
        tables=("robot_abort_runs.csv",),
        caption="Per abort threshold, a 2x2 grid: top left, cumulative successes; top right, "
        "the share of seeds with both pegs in by each step; bottom left, how often the guard "
        "aborts; bottom right, each episode's closest approach (median, quartiles over seeds); "
        "the selected learner solid, the literal one dashed.",
        claims=("C11",),
        judges="the share of seeds with both pegs in within 1,200 steps, per threshold.",
    ),
    Figure(
        stem="robot_log_v1", title="The robot experiment (emulated) on the calibrated v1 tasks: "
        "one run", notebook="04_robot_log", plot="experiments.plot_robot_log_v1",
        tables=("robot_log_emulated_v1.csv",), v1_figure="robot",
        caption="The emulated robot run on DoublePegRobot-v1 (v1's calibrated guard, ours' best "
        "task-B configuration on v1): peg-tip visitation, the peak force and torque of each "
        "step against their thresholds, and each episode's closest approach to insertion.",
        claims=("C11",),
        judges="whether both pegs go in within 1,200 steps (one run, v1 tasks).",
    ),
    Figure(
        stem="robot_abort_sensitivity_v1",
        title="The robot experiment (emulated) on the calibrated v1 tasks: abort threshold",
        notebook="04_robot_log", plot="experiments.plot_robot_abort_v1",
        tables=("robot_abort_runs_v1.csv",), v1_figure="robot",
        caption="As the abort-threshold figure, on DoublePegRobot-v1 at multiples of v1's "
        "calibrated guard (0.5x, 1x, 2x by default): cumulative successes, the share of seeds "
        "with both pegs in by each step, how often the guard aborts, and each episode's "
        "closest approach.",
        claims=("C11",),
        judges="the share of seeds with both pegs in within 1,200 steps, per threshold, on the "
        "v1 tasks.",
    ),
    Figure(
        stem="learner_health", title="Learner health over a run", notebook="06_learner_health",
        plot="experiments.screening_plot.plot_learner_health", tables=("screening_runs.csv",),
        caption="The screening's health measures over episodes (dead heads, UCB range and "
        "spread, novelty ratio, mean range), mean +- s.e. over seeds, literal vs selected.",
        claims=("C1",),
        judges="whether each method's uncertainty signal works in the configuration it is "
        "judged on.",
    ),
    Figure(
        stem="screening", title="The pre-registered screening study", notebook="06_learner_health",
        plot="experiments.screening_plot.plot_screening", tables=("screening_runs.csv",),
        caption="Per configuration of the screening grid: successful episodes and the three "
        "health medians against their thresholds; the selection marked.",
        claims=("C1",),
        judges="which configuration each method is judged on (selection rule: "
        "docs/learner-health.md).",
    ),
    _screening_v1(
        "learner_health", "Learner health over a run, v1 tasks",
        "The screening on the calibrated v1 tasks: its health measures over episodes, mean +- "
        "s.e. over seeds, literal vs selected.",
        "whether each method's uncertainty signal works on v1 in the configuration it is "
        "judged on there."),
    _screening_v1(
        "screening", "The screening study on the v1 tasks",
        "Per configuration of the screening grid on the v1 tasks: successful episodes and the "
        "three health medians against their thresholds; the selection marked.",
        "which configuration each method is judged on in the v1 tasks (the same selection "
        "rule: docs/learner-health.md, Screening on v1)."),
    Figure(
        stem="bench_ddpg", title="Our DDPG against stable-baselines3", notebook="",
        plot="benchmarks.ddpg.run", tables=("bench_ddpg.json",), formats=("png",),
        made_by="make bench-ddpg", profiles=("default",),
        caption="Pendulum-v1 learning curves of our DDPG and of stable-baselines3's with the "
        "same settings, per seed.",
        judges="a check of the DDPG that Fig. 5 uses (docs/benchmarks.md).",
    ),
)
"""Every figure, in reading order (the notebooks' order)."""


def by_stem() -> dict[str, Figure]:
    """Stem -> figure."""
    return {f.stem: f for f in FIGURES}


def plot_function(fig: Figure) -> Callable[..., Any]:
    """The library function ``fig.plot`` names (``module.function`` under ``pegexplore``)."""
    module, _, name = fig.plot.rpartition(".")
    return getattr(importlib.import_module(f"pegexplore.{module}"), name)
