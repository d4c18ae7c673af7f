"""Bad input through the Python API: a `reach.InputError` (or `reach.ReachError`) naming the
argument, field or file and the problem; never a PanicException, never a crash, never a silent
garbage result."""

import threading

import numpy as np
import pytest

import reach


def run_in_thread(f):
    """f() on another thread: its result, or the exception it raised."""
    out = {}

    def target():
        try:
            out["value"] = f()
        except BaseException as e:  # noqa: BLE001 - a PanicException is a BaseException
            out["error"] = e

    th = threading.Thread(target=target)
    th.start()
    th.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


def test_estimator_and_fish_work_from_another_thread():
    """A live estimator fed by a worker thread (a robot's I/O thread) is ordinary use: it must
    not raise pyo3's PanicException ("unsendable, but sent to another thread")."""
    est = reach.Estimator("ucsd-3")
    est.push(0.0, [0.0, 0.0, 0.0])
    hat, sd = run_in_thread(lambda: est.push(1 / 12, [0.0, 0.0, 0.0]))
    assert hat.shape == sd.shape == (3,)
    # Back on the creating thread, the estimator saw both samples.
    assert est.counters()["samples"] == 2
    # Created on one thread, dropped on another.
    other = run_in_thread(lambda: reach.Estimator("ucsd-3"))
    assert run_in_thread(lambda: other.n_sensors) == 3
    del other
    fish = reach.Fish("ucsd-3")
    assert run_in_thread(lambda: fish.step([0.1, 0.0, 0.0])) == pytest.approx(0.01)
    assert fish.t == pytest.approx(0.01)
