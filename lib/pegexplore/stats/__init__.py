"""Statistics (scipy.stats only): :mod:`.estimates` (curves, bootstrap intervals, tests, effect
sizes) and :mod:`.verdicts` (the report's verdict rule)."""
