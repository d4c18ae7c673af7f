"""REACH: real-time estimator of actuator control and health for soft swimming robots.

The Rust implementation (the same code as the ``reach`` command) from Python:

* ``reach.simulate(scenario)`` -- a scenario run: truth, measurements and estimate as numpy
  arrays keyed by the CSV column names of ``reach simulate``, and its summary as a dict;
* ``reach.Estimator(scenario, calibration=..., stiffness=..., delay_s=...)`` -- live samples:
  ``est.push(t, z, present)`` returns the health mean and sd, the numbers ``reach stream`` gives;
  ``z`` holds one value per actuator (a trial log's row), or for a robot with an IMU or a GPS
  one per measurement row, in the order of ``est.measurement_names`` (``layout="measurements"``);
* ``reach.replay(path, ...)`` -- a recorded trial log, as ``reach replay``;
* ``reach.Fish(design)`` -- the simulated body, stepped with your own torques;
* ``reach.observability(scenario, sensor="bend", placements="all")`` -- sensor placements
  ranked by the Cramér-Rao bound on each actuator's health, as ``reach observability``.

Bad input raises ``reach.InputError`` (a ``ValueError``) with the command's message (file,
field or line); a run-time failure raises ``reach.ReachError`` (a ``RuntimeError``). An
argument of the wrong type (``est.push("abc", z)``, ``Fish(dt=None)``, ``steps_per_sample=1.5``,
a path that is no str) raises ``reach.InputTypeError``, both an ``InputError`` and a
``TypeError``, whose message names the argument, the type it needs and the type it got
(``t: expected a real number, got str``).

A ``numpy.ma.MaskedArray`` keeps its mask: in ``Estimator.push`` a masked entry of ``z`` is a
sensor without a reading (as NaN or ``present=False``); where a mask means nothing (``torques``
of ``Fish.step``, ``present``, values of a dict scenario) a masked entry is refused with
``InputError`` naming the argument, and an array with nothing masked is taken as its data.
"""

from ._native import (
    Estimator,
    Fish,
    InputError,
    InputTypeError,
    ReachError,
    Run,
    __version__,
    observability,
    replay,
    scenario_toml,
    simulate,
)

__all__ = [
    "Estimator",
    "Fish",
    "InputError",
    "InputTypeError",
    "ReachError",
    "Run",
    "__version__",
    "observability",
    "replay",
    "scenario_toml",
    "simulate",
]
