"""Experiment profiles: how big each figure's experiments are (``make figures PROFILE=...``).

A profile is a TOML file beside this module, validated into :class:`Profile`:

- ``smoke``: the whole pipeline on tiny but real runs (part of ``make test``; minutes);
- ``quick``: 3 seeds, shorter runs, a subset of the conditions (34 minutes here);
- ``default``: the paper's protocol shape (ten seeds, every condition) on a reduced grid
  (estimated 4.5 hours here from the measured per-run times);
- ``paper``: the full grid, for a Ray cluster (``make figures PROFILE=paper RAY_ADDRESS=...``).

Every reduction relative to the paper is listed in ``docs/deviations.md``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from ...config import Config, ConfigError, from_mapping, load_toml, require
from ...methods import METHOD_ORDER

PROFILE_DIR = Path(__file__).resolve().parent
SELECTED_FIGURES = ("fig3", "fig4", "design", "fig5", "robot")
"""Figures that can run the selected learner configurations (``selected_figures``)."""
V1_FIGURES = ("fig3", "fig4", "design", "fig5", "robot")
"""Figures that can also run on the calibrated v1 tasks (``v1_figures``)."""
V1_AFTER_FIG3 = ("fig4", "design", "fig5", "robot")
"""v1 figures run at ours' best v1 Fig. 3 configuration (fig5: from its seed closest to the
mean): they need ``fig3`` in ``v1_figures``."""
PROFILE_NAMES = tuple(sorted(p.stem for p in PROFILE_DIR.glob("*.toml")))
"""The profiles that exist (one TOML file each)."""


@dataclasses.dataclass(frozen=True)
class Profile(Config):
    """The scale of every experiment of the workbook."""

    name: str = "default"
    """Profile name (the TOML file's stem)."""
    seeds: list[int] = dataclasses.field(default_factory=lambda: list(range(10)))
    """Seeds per configuration (the paper: ten)."""
    tasks: list[str] = dataclasses.field(default_factory=lambda: ["A", "B"])
    """Tasks of Figs. 3 and 5."""
    episodes: dict[str, int] = dataclasses.field(default_factory=lambda: {"A": 100, "B": 200})
    """Exploration episodes per run, per task (Fig. 5 needs >= 80 on A and 160 on B)."""
    base: dict[str, Any] = dataclasses.field(default_factory=dict)
    """ExplorationConfig fields shared by every exploration run (dotted keys for nested)."""
    grid: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Per method, a table of field -> list of values searched (Fig. 3's grid search)."""
    methods: list[str] = dataclasses.field(
        default_factory=lambda: list(METHOD_ORDER))
    """Methods of Fig. 3 (the first three are the paper's; the others extra lines)."""
    steering_noise: list[float] = dataclasses.field(default_factory=lambda: [0.1, 0.3, 0.5])
    """Fig. 4: std of the additive Gaussian noise on the steering action ('normal-STD')."""
    steering_rotation: list[float] = dataclasses.field(default_factory=lambda: [5.0, 10.0, 30.0])
    """Fig. 4: rotation angles in degrees, each around one axis (1D) and all three (3D)."""
    design_ablations: bool = True
    """Also run claims C9 (bhat = b) and C10 (more sampled actions) on task A."""
    n_samples_ablation: list[int] = dataclasses.field(default_factory=lambda: [400])
    """C10: sampled-action counts compared with the default 100."""
    demo_episodes: dict[str, int] = dataclasses.field(default_factory=lambda: {"A": 80, "B": 160})
    """Fig. 5: exploration episodes given to DDPGfD, per task (the paper: 80 and 160)."""
    ddpg_noises: list[str] = dataclasses.field(
        default_factory=lambda: ["normal_0.2", "ou_0.2", "adaptive-param_0.2"])
    """Fig. 5: DDPG-from-scratch noise settings (the grid over noise parameters)."""
    ddpgfd_noise: str = "normal_0.2"
    """Fig. 5: the exploration noise of DDPG from exploration data ("the same setup")."""
    ddpg_steps: dict[str, int] = dataclasses.field(
        default_factory=lambda: {"A": 60_000, "B": 80_000})
    """Fig. 5: DDPG training env steps per task (200 per episode at most)."""
    bc_steps: int = 20_000
    """Claim C8: gradient steps of behaviour cloning on the exploration data."""
    ddpg_eval_every: int = 10
    """Fig. 5: evaluate the deterministic policy every k training episodes."""
    ddpg_eval_episodes: int = 5
    """Fig. 5: evaluation episodes per evaluation."""
    ddpg_base: dict[str, Any] = dataclasses.field(default_factory=dict)
    """DDPGConfig fields shared by every Fig. 5 run."""
    robot_episodes: int = 30
    """Robot-scale emulation: exploration episodes (2 random ones first, as on the robot)."""
    robot_abort_scales: list[float] = dataclasses.field(default_factory=lambda: [1.0])
    """C11's sensitivity to the force-torque guard: the robot emulation is also run over all
    seeds with the calibrated abort thresholds (geometry.FT_FORCE_THRESHOLD and
    FT_TORQUE_THRESHOLD) multiplied by each of these factors."""

    selected_figures: list[str] = dataclasses.field(default_factory=list)
    """Figures that also run every method at its selected learner configuration
    (``learner_preset="selected"``; :mod:`pegexplore.learner.presets`) beside the literal one:
    ``fig3`` (on ``selected_tasks``), and at ours' best selected Fig. 3 configuration
    ``fig4`` (task A), ``design`` (C9/C10, task A), ``fig5`` (the demonstrations, DDPGfD and
    behaviour cloning on each task of ``selected_tasks``) and ``robot`` (the emulated robot run
    and its abort sensitivity, task B's configuration). A figure not listed keeps its literal
    rows only."""
    selected_tasks: list[str] = dataclasses.field(default_factory=lambda: ["A", "B"])
    """Tasks (of ``tasks``) on which the selected configurations are run."""

    v1_figures: list[str] = dataclasses.field(default_factory=list)
    """Figures also run on the calibrated v1 tasks (``ExplorationConfig.env_version="v1"``;
    docs/calibration.md) beside their v0 rows: ``fig3`` (every method of ``methods`` on every
    task of ``tasks``, the same grid and seeds, into ``data/fig3_v1_runs.csv``); at ours' best
    v1 Fig. 3 configuration on task A (so with ``fig3`` listed too) ``fig4`` (every steering
    condition, ``data/fig4_v1_runs.csv``) and ``design`` (C9/C10,
    ``data/fig3_design_v1.csv``); ``fig5`` (Fig. 5's variants on the v1 tasks from the v1
    Fig. 3 table's demonstrations, plus stable-baselines3's SAC from scratch as a reference
    line, into ``data/fig5_demos_v1.csv`` and ``data/fig5_v1_runs.csv``); and ``robot`` (the
    emulated robot run and its abort sensitivity on ``DoublePegRobot-v1``, at ours' best
    task-B configuration of the v1 Fig. 3 table, with v1's calibrated guard, into
    ``data/robot_abort_runs_v1.csv``). Nothing runs while the v1 Fig. 3 table is not written.
    Empty: v0 only."""
    v1_episodes: dict[str, int] = dataclasses.field(default_factory=dict)
    """Exploration episodes per task on v1 (missing tasks: ``episodes``); fixed by the
    episode-count rule of docs/calibration.md from the quick profile's v1 runs."""
    v1_base: dict[str, Any] = dataclasses.field(default_factory=dict)
    """ExplorationConfig fields of every v1 run, on top of ``base`` (dotted keys)."""
    sac_steps: dict[str, int] = dataclasses.field(default_factory=dict)
    """Fig. 5 on v1: training env steps of the SAC reference per task (missing tasks: DDPG
    from scratch's, ``ddpg_steps`` plus the exploration data's episodes)."""

    screening: dict[str, Any] = dataclasses.field(default_factory=dict)
    """The pre-registered screening study (:mod:`pegexplore.experiments.screening`;
    ``docs/learner-health.md``): ``task``, ``seeds``, ``episodes``, ``base`` (fields
    shared by its runs, dotted keys) and ``grid`` (per method, field -> list of values).
    Empty: the profile has no screening study."""

    def check(self) -> None:
        require(len(self.seeds) >= 1 and len(set(self.seeds)) == len(self.seeds), "seeds",
                "a non-empty list of distinct integers", self.seeds)
        require(all(s >= 0 for s in self.seeds), "seeds", "non-negative", self.seeds)
        require(set(self.tasks) <= {"A", "B"} and bool(self.tasks), "tasks", "a subset of A, B",
                self.tasks)
        for key in ("episodes", "demo_episodes", "ddpg_steps"):
            d = getattr(self, key)
            require(isinstance(d, dict) and all(t in d and isinstance(d[t], int) and d[t] > 0
                                                for t in self.tasks),
                    key, "a table with a positive integer per task", d)
        require(all(self.demo_episodes[t] <= self.episodes[t] for t in self.tasks),
                "demo_episodes", "at most the exploration episodes of each task",
                self.demo_episodes)
        require(self.ddpg_eval_every >= 1, "ddpg_eval_every", "an integer >= 1",
                self.ddpg_eval_every)
        require(self.ddpg_eval_episodes >= 1, "ddpg_eval_episodes", "an integer >= 1",
                self.ddpg_eval_episodes)
        require(self.bc_steps >= 1, "bc_steps", "an integer >= 1", self.bc_steps)
        require(self.robot_episodes >= 3, "robot_episodes", "an integer >= 3",
                self.robot_episodes)
        scales = self.robot_abort_scales
        require(isinstance(scales, list) and len(scales) >= 1
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
                        for v in scales) and len(set(scales)) == len(scales),
                "robot_abort_scales", "a non-empty list of distinct positive numbers", scales)
        require(set(self.selected_figures) <= set(SELECTED_FIGURES), "selected_figures",
                "a subset of " + ", ".join(SELECTED_FIGURES), self.selected_figures)
        require(set(self.selected_tasks) <= {"A", "B"}, "selected_tasks", "a subset of A, B",
                self.selected_tasks)
        # Fig. 5's views and C6 compare the tasks on one learner's data: all tasks or none
        require("fig5" not in self.selected_figures or set(self.tasks) <= set(self.selected_tasks),
                "selected_tasks", "every task of `tasks` when `selected_figures` lists fig5",
                self.selected_tasks)
        require(set(self.v1_figures) <= set(V1_FIGURES), "v1_figures",
                "a subset of " + ", ".join(V1_FIGURES), self.v1_figures)
        require("fig3" in self.v1_figures or not set(V1_AFTER_FIG3) & set(self.v1_figures),
                "v1_figures", "a list with fig3 when it lists " + " or ".join(V1_AFTER_FIG3)
                + " (they run at Fig. 3 v1's best configuration)", self.v1_figures)
        require(isinstance(self.v1_episodes, dict)
                and all(t in ("A", "B") and isinstance(n, int) and not isinstance(n, bool)
                        and n > 0 for t, n in self.v1_episodes.items()),
                "v1_episodes", "a table of a positive integer per task", self.v1_episodes)
        require("fig5" not in self.v1_figures or all(
            self.demo_episodes[t] <= v1_episodes(self, t) for t in self.tasks),
                "demo_episodes", "at most the v1 exploration episodes of each task when "
                "v1_figures lists fig5", self.demo_episodes)
        require(isinstance(self.sac_steps, dict)
                and all(t in ("A", "B") and isinstance(n, int) and not isinstance(n, bool)
                        and n > 0 for t, n in self.sac_steps.items()),
                "sac_steps", "a table of a positive integer per task", self.sac_steps)
        require("env_version" not in self.v1_base, "v1_base",
                "fields other than env_version (v1 runs set it themselves)", self.v1_base)
        sc = self.screening
        if sc:
            require(set(sc) <= {"task", "seeds", "episodes", "base", "grid"}, "screening",
                    "a table of task, seeds, episodes, base and grid", sorted(sc))
            require(sc.get("task") in ("A", "B"), "screening.task", "A or B", sc.get("task"))
            seeds = sc.get("seeds")
            require(isinstance(seeds, list) and len(seeds) >= 1 and len(set(seeds)) == len(seeds)
                    and all(isinstance(s, int) and s >= 0 for s in seeds), "screening.seeds",
                    "a non-empty list of distinct non-negative integers", seeds)
            n = sc.get("episodes")
            require(isinstance(n, int) and n >= 1, "screening.episodes", "an integer >= 1", n)
            grid = sc.get("grid")
            require(isinstance(grid, dict) and bool(grid)
                    and all(isinstance(g, dict) and all(isinstance(v, list) and v
                                                        for v in g.values())
                            for g in grid.values()),
                    "screening.grid", "a table per method of field -> non-empty list", grid)
            require(isinstance(sc.get("base", {}), dict), "screening.base", "a table",
                    sc.get("base"))


def v1_episodes(profile: Profile, task: str) -> int:
    """Exploration episodes of ``task`` on the v1 tasks (:attr:`Profile.v1_episodes`, else
    :attr:`Profile.episodes`)."""
    return profile.v1_episodes.get(task, profile.episodes[task])


def load_profile(name: str) -> Profile:
    """The profile called ``name``; an unknown name lists the valid ones."""
    if name not in PROFILE_NAMES:
        raise ConfigError(f"unknown profile {name!r}; valid profiles: {', '.join(PROFILE_NAMES)}")
    values = load_toml(PROFILE_DIR / f"{name}.toml")
    values.setdefault("name", name)
    return from_mapping(Profile, values)
