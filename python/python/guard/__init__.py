"""GUARD's digital twin from Python.

``run_season`` runs a season as ``guard season`` does (the same event log,
byte for byte); ``Twin`` holds a farm, its plan and a scenario and flies
episodes of nights, with the scenario's policy, a learned one, or answered
decision by decision from Python. ``guard.env`` has the Gymnasium and
PettingZoo environments over it, ``guard.es`` a policy search that trains
a supervisor the Rust side runs, and ``guard.sweep`` season sweeps on Ray.
The mission's safety shield always stays in Rust.
"""

from ._twin import ACTIONS, FEATURE_NAMES, Episode, Twin, run_season

__all__ = ["ACTIONS", "FEATURE_NAMES", "Episode", "Twin", "run_season"]
