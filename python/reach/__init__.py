"""REACH: real-time estimator of actuator control and health for soft swimming robots.

The Rust implementation (the same code as the ``reach`` command) from Python:

* ``reach.simulate(scenario)`` -- a scenario run: truth, measurements and estimate as numpy
  arrays keyed by the CSV column names of ``reach simulate``, and its summary as a dict;
* ``reach.Estimator(scenario, calibration=..., stiffness=..., delay_s=...)`` -- live samples:
  ``est.push(t, z, present)`` returns the health mean and sd, the numbers ``reach stream`` gives;
* ``reach.replay(path, ...)`` -- a recorded trial log, as ``reach replay``;
* ``reach.Fish(design)`` -- the simulated body, stepped with your own torques.

Bad input raises ``reach.InputError`` (a ``ValueError``) with the command's message (file,
field or line); a run-time failure raises ``reach.ReachError`` (a ``RuntimeError``).
"""

from ._native import (
    Estimator,
    Fish,
    InputError,
    ReachError,
    Run,
    __version__,
    replay,
    scenario_toml,
    simulate,
)

__all__ = [
    "Estimator",
    "Fish",
    "InputError",
    "ReachError",
    "Run",
    "__version__",
    "replay",
    "scenario_toml",
    "simulate",
]
