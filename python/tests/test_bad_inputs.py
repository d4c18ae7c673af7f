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


@pytest.mark.parametrize(
    "z, shape",
    [
        (None, "()"),
        (0.0, "()"),
        ([[0.0, 0.0, 0.0]], "(1, 3)"),
        (np.zeros((3, 1)), "(3, 1)"),
    ],
)
def test_push_z_of_the_wrong_shape_names_z(z, shape):
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError) as e:
        est.push(0.0, z)
    msg = str(e.value)
    assert "z: expected a 1-D array-like of 3 values" in msg and shape in msg, msg
    # The refused sample left the estimator unchanged and usable.
    hat, _ = est.push(0.0, [0.0, 0.0, 0.0])
    assert np.all(np.isfinite(hat))


def test_push_z_that_is_no_number_names_z():
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError, match=r"z: .*could not convert string to float"):
        est.push(0.0, ["a", "b", "c"])
    with pytest.raises(reach.InputError, match=r"present: expected a 1-D array-like"):
        est.push(0.0, [0.0, 0.0, 0.0], [[True, True, True]])


def test_fish_step_with_torques_of_the_wrong_shape_names_torques():
    fish = reach.Fish("ucsd-3")
    for bad in (None, [[0.0, 0.0, 0.0]], np.zeros((3, 1))):
        with pytest.raises(reach.InputError, match=r"torques: expected a 1-D array-like of 3"):
            fish.step(bad)
    with pytest.raises(reach.InputError, match="torques: .*could not convert"):
        fish.step(["a", "b", "c"])
    with pytest.raises(reach.InputError, match=r"torques: .*got str of shape \(\)"):
        fish.step("abc")
    assert fish.t == 0.0
    # Other dtypes and strides still convert as numpy casts them.
    fish.step(np.zeros(3, dtype=np.float32))
    fish.step(np.zeros(6)[::2])
    assert fish.t == pytest.approx(0.02)


def test_push_refuses_a_negative_time_like_reach_stream():
    """A log row with t < 0 is a bad row for `reach stream` (formats.md: t >= 0); `push` is one
    row of the stream, so the first sample cannot be negative either."""
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError, match=r"t = -1 s: the time is negative"):
        est.push(-1.0, [0.0, 0.0, 0.0])
    assert est.counters()["samples"] == 0
    est.push(0.0, [0.0, 0.0, 0.0])
    assert est.counters()["samples"] == 1


@pytest.mark.parametrize("design", [object(), b"ucsd-3", {"name": object()}])
def test_fish_design_that_is_no_design_names_design(design):
    with pytest.raises(reach.InputError, match="design: expected None, a preset name or a dict"):
        reach.Fish(design)


def test_fish_design_with_nan_is_refused_naming_design():
    with pytest.raises(reach.InputError, match="design: .*finite values .*Out of range float"):
        reach.Fish({"name": "x", "segments": [float("nan")]})


@pytest.mark.parametrize("value, shown", [(float("nan"), "NaN"), (float("inf"), "inf")])
def test_scenario_dict_with_a_non_finite_number_names_the_field(value, shown):
    """A dict scenario is the TOML document it spells, and TOML spells nan and inf: the
    message is the TOML one, naming `run.duration`, not a JSON parser's column."""
    with pytest.raises(reach.InputError) as e:
        reach.simulate({"run": {"duration": value}})
    msg = str(e.value)
    assert "<dict>" in msg and "run.duration" in msg and shown in msg, msg
    with pytest.raises(reach.InputError, match=r"<dict>: field `run.duration`: must be a positive"):
        reach.Estimator({"run": {"duration": value}})


def test_scenario_dict_with_a_value_of_no_toml_type_names_the_key():
    with pytest.raises(reach.InputError, match=r"`run.name`: a value of type `object` has no"):
        reach.simulate({"run": {"duration": 0.1, "name": object()}})
    with pytest.raises(reach.InputError, match=r"field `run.seed`: .*out of range"):
        reach.simulate({"run": {"duration": 0.1, "seed": 2**64}})
    with pytest.raises(reach.InputError, match=r"field `run`: key 1 is not a str"):
        reach.simulate({"run": {1: 2}})
    d = {"run": {"duration": 0.1}}
    d["run"]["self"] = d
    with pytest.raises(reach.InputError, match="nested more than"):
        reach.simulate(d)


def test_scenario_dict_takes_numpy_values_and_tuples():
    d = {
        "run": {"duration": np.float64(0.1), "seed": np.int64(3)},
        "gait": {"amplitude": np.full(5, 7.0)},
        "filter": {"health_bounds": (0.0, 1.5)},
    }
    text = reach.scenario_toml(d)
    assert "seed = 3" in text and "amplitude = [7.0, 7.0, 7.0, 7.0, 7.0]" in text, text
    run = reach.simulate(d)
    assert len(run.estimate["t"]) == 11


def test_fish_step_that_diverges_raises_and_keeps_the_body():
    """A finite but absurd torque makes the integrator produce NaN: the step is refused with
    reach.ReachError instead of returning NaN positions silently, and the fish is unchanged."""
    fish = reach.Fish("ucsd-3")
    fish.step([0.1, 0.0, 0.0])
    before = fish.node_positions()
    with pytest.raises(reach.ReachError, match=r"step at t = 0.01 s: the body diverged"):
        fish.step([1e300, 0.0, 0.0])
    assert fish.t == pytest.approx(0.01)
    np.testing.assert_array_equal(fish.node_positions(), before)
    fish.step([0.1, 0.0, 0.0])
    assert np.all(np.isfinite(fish.node_positions())) and fish.t == pytest.approx(0.02)
