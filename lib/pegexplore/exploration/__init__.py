"""Sec. IV's exploration and what observes it, one module each (imported from the modules
themselves; this package re-exports nothing, so importing one stays light):

- :mod:`.config`: :class:`~.config.ExplorationConfig`, one run's config;
- :mod:`.explorer`: the exploration loop (:class:`~.explorer.Explorer`) and its step record;
- :mod:`.follower`: Sec. IV's rule for following waypoints and the phase codes of the steps;
- :mod:`.steering`, :mod:`.planner`: the steering function and its perturbations (Fig. 4),
  Powell over waypoints;
- :mod:`.runner`: one run's directory and ``pegexplore explore``;
- :mod:`.health`: the learner-health probes of every run; :mod:`.landscape`: the UCB landscape
  from saved network states; :mod:`.visits`: where a run went (C12);
- :mod:`.difficulty`: the learner-free controls' episodes the simulator calibration measures.
"""
