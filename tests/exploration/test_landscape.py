"""The UCB landscape over a run (Sec. IV's planner objective): snapshots of a run's network are
small, load without pickles, redraw the same landscape, and record the run they came from."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from pegexplore.exploration import landscape
from pegexplore.exploration.config import ExplorationConfig


def _cfg(method: str = "ours", episodes: int = 4) -> ExplorationConfig:
    return ExplorationConfig(task="A", method=method, episodes=episodes, random_episodes=1,
                             seed=3, planner_max_evals=20, learner_preset="literal",
                             learner={"hidden": 8, "n_heads": 3})


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    run = landscape.record(_cfg(), episodes=(2, -1))
    path = landscape.save(tmp_path_factory.mktemp("snap") / "ours.npz", run)
    return run, path


def test_snapshots_keep_the_planned_episodes_and_the_run_they_come_from(recorded) -> None:
    run, _ = recorded
    assert [s.episode for s in run.snapshots] == [2, 4]
    assert len(run.success) == 4 and set(run.success) <= {"0", "1"}
    assert all(s.waypoints.shape == (5, 3) for s in run.snapshots)
    # the weights change between the snapshots (the run learned in between)
    a, b = (s.params for s in run.snapshots)
    assert any(not np.array_equal(a[k], b[k]) for k in a)


def test_a_saved_run_loads_without_pickles_and_redraws_the_same_landscape(recorded) -> None:
    run, path = recorded
    with np.load(path, allow_pickle=False) as z:  # no object arrays in the file
        assert all(z[k].dtype != object for k in z.files)
    back = landscape.load(path)
    assert back.config == run.config and back.success == run.success
    assert path.stat().st_size < 1.2 * run.nbytes() + 20_000
    for s0, s1 in zip(run.snapshots, back.snapshots, strict=True):
        np.testing.assert_array_equal(s0.waypoints, s1.waypoints)
        np.testing.assert_array_equal(landscape.landscape(run, s0, 9),
                                      landscape.landscape(back, s1, 9))


def test_the_landscape_is_the_networks_max_ucb(recorded) -> None:
    """At each grid state, the value drawn is max over the fixed action set of the network's
    UCB (kappa * variance above the mean), not, say, the mean alone."""
    run, _ = recorded
    snap = run.snapshots[-1]
    grid = landscape.landscape(run, snap, 5)
    net = landscape.network(run, snap)
    xs = np.linspace(-1, 1, 5)
    s = torch.tensor([[xs[1], xs[3], 0.0]], dtype=torch.float32)  # row = y, column = x
    gen = torch.Generator().manual_seed(0)
    actions = torch.rand((landscape.LANDSCAPE_ACTIONS, 3), generator=gen) * 2 - 1
    kappa = run.config["learner"]["kappa"]
    with torch.inference_mode():
        ucb = net.ucb(s.expand(len(actions), 3), actions, kappa, "var")  # (M,)
        mean_only = net.ucb(s.expand(len(actions), 3), actions, 0.0, "var").max().item()
    assert grid[3, 1] == pytest.approx(ucb.max().item(), rel=1e-4, abs=1e-5)
    assert grid[3, 1] != pytest.approx(mean_only, rel=1e-6, abs=1e-7)


def test_snapshot_episodes_outside_the_run_or_unplanned_are_refused() -> None:
    with pytest.raises(ValueError, match=r"outside 1\.\.4"):
        landscape.resolve_episodes((0, 5), 4)
    with pytest.raises(ValueError, match="not planned"):
        landscape.record(_cfg(episodes=2), episodes=(1,))


def test_the_figure_has_a_panel_per_snapshot_and_one_scale_per_row(recorded) -> None:
    run, _ = recorded
    fig = landscape.plot([landscape.grids(run, "ours", n=9), landscape.grids(run, "again", 9)])
    images = [ax.images[0] for ax in fig.axes if ax.images]
    assert len(images) == 4
    assert len({im.get_clim() for im in images[:2]}) == 1  # one scale per row
    assert all(im.get_clim()[1] == 0.0 for im in images)  # relative to each panel's peak
    assert images[0].get_array().max() == pytest.approx(0.0)


def test_saved_grids_are_the_landscapes_and_know_their_runs(recorded, tmp_path) -> None:
    """The grid file holds each snapshot's landscape as computed from the weights, with the
    plan and goal to draw; it is current only for the same runs and episodes."""
    run, _ = recorded
    rows = [landscape.grids(run, "ours")]
    path = landscape.save_grids(tmp_path / "grids.npz", rows)
    with np.load(path, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
    (back,) = landscape.load_grids(path)
    assert (back.title, back.config_hash, back.episodes) == ("ours", run.config_hash, [2, 4])
    for s, w, g in zip(run.snapshots, back.waypoints, back.grids, strict=True):
        np.testing.assert_array_equal(w, s.waypoints)
        assert g.shape == (landscape.GRID, landscape.GRID)
        # the same computation on one machine: the same values
        np.testing.assert_array_equal(g, landscape.landscape(run, s).astype(np.float32))
    assert landscape.grids_are_current(path, [run])
    assert not landscape.grids_are_current(path, [run, run])
    other = dataclasses.replace(run, config_hash="0" * 12)
    assert not landscape.grids_are_current(path, [other])
    assert not landscape.grids_are_current(tmp_path / "missing.npz", [run])
