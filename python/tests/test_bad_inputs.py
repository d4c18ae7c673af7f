"""Bad input through the Python API: a `reach.InputError` (or `reach.ReachError`) naming the
argument, field or file and the problem; never a PanicException, never a crash, never a silent
garbage result."""

import inspect
import pathlib
import threading
import warnings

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
    with pytest.raises(reach.InputError, match=r"z: expected real numbers .*dtype <U1 \(text"):
        est.push(0.0, ["a", "b", "c"])
    with pytest.raises(reach.InputError, match=r"present: expected a 1-D array-like"):
        est.push(0.0, [0.0, 0.0, 0.0], [[True, True, True]])


def test_fish_step_with_torques_of_the_wrong_shape_names_torques():
    fish = reach.Fish("ucsd-3")
    for bad in (None, [[0.0, 0.0, 0.0]], np.zeros((3, 1))):
        with pytest.raises(reach.InputError, match=r"torques: expected a 1-D array-like of 3"):
            fish.step(bad)
    with pytest.raises(reach.InputError, match="torques: expected real numbers .*text"):
        fish.step(["a", "b", "c"])
    with pytest.raises(reach.InputError, match=r"torques: .*got str of shape \(\)"):
        fish.step("abc")
    assert fish.t == 0.0
    # Other dtypes and strides still convert as numpy casts them.
    fish.step(np.zeros(3, dtype=np.float32))
    fish.step(np.zeros(6)[::2])
    assert fish.t == pytest.approx(0.02)


@pytest.mark.parametrize(
    "z, what",
    [
        (np.array([True, False, True]), "dtype bool"),
        ([True, False, True], "dtype bool"),
        (np.array([0.01 + 0.5j] * 3), "dtype complex128"),
        (np.array(["2020-01-01"] * 3, dtype="datetime64[D]"), "dtype datetime64"),
        (np.array(["0.01"] * 3), "dtype <U4"),
        (["0.01", "0.02", "0.03"], "dtype <U4"),
        (np.array([0.01, "x", 0.02], dtype=object), "an entry of type str"),
        (np.array([0.01, True, 0.02], dtype=object), "an entry of type bool"),
    ],
)
def test_z_and_torques_that_are_no_real_numbers_are_refused_not_cast(z, what):
    """numpy's cast read True as 1 rad, a complex number as its real part, a date as its day
    count (18 262: every health estimate went to its bound) and "0.01" as 0.01."""
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError, match=r"t = 0 s: z: expected real numbers") as e:
        est.push(0.0, z)
    assert what in str(e.value), str(e.value)
    assert est.counters()["samples"] == 0
    fish = reach.Fish("ucsd-3")
    with pytest.raises(reach.InputError, match=r"^torques: expected real numbers") as e:
        fish.step(z)
    assert what in str(e.value), str(e.value)
    assert fish.t == 0.0
    # What stays accepted: ints (ADC counts), float16/32 and, in a list, None for no reading.
    est.push(0.0, np.array([0, 1, 2], dtype=np.int16))
    est.push(1 / 12, np.zeros(3, dtype=np.float16))
    hat, _ = est.push(2 / 12, [0.01, None, 0.02])
    assert np.all(np.isfinite(hat)) and est.counters()["samples"] == 3
    # None is a sensor without a reading, as NaN is: the same estimate to the bit.
    twin = reach.Estimator("ucsd-3")
    twin.push(0.0, np.array([0, 1, 2], dtype=np.int16))
    twin.push(1 / 12, np.zeros(3, dtype=np.float16))
    assert np.array_equal(twin.push(2 / 12, [0.01, np.nan, 0.02])[0], hat)
    fish.step([0, 0, 0])
    assert fish.t > 0.0


def test_push_refuses_a_bend_beyond_a_full_turn_like_reach_stream():
    """z in degrees (22.5 for 0.39 rad) was taken as a robot bending 22.5 rad."""
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError, match=r"t = 0 s: z\[1\]: a bend angle of 22.5 rad .*degrees"):
        est.push(0.0, [0.1, 22.5, 0.1])
    assert est.counters()["samples"] == 0
    # Within a full turn it is a reading; a sensor marked absent is not read at all.
    est.push(0.0, [0.1, 6.2, 0.1])
    est.push(1 / 12, [0.1, 22.5, 0.1], [True, False, True])
    assert est.counters()["samples"] == 2


def test_push_refuses_a_negative_time_like_reach_stream():
    """A log row with t < 0 is a bad row for `reach stream` (formats.md: t >= 0); `push` is one
    row of the stream, so the first sample cannot be negative either."""
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError, match=r"t = -1 s: the time is negative"):
        est.push(-1.0, [0.0, 0.0, 0.0])
    assert est.counters()["samples"] == 0
    est.push(0.0, [0.0, 0.0, 0.0])
    assert est.counters()["samples"] == 1


def test_push_refuses_a_time_beyond_a_recordings_bound_like_reach_stream():
    """`reach stream` refuses a row at t >= 1.8e10 s (570 years, where run.mcap's integer
    nanoseconds end; a clock in ns read as s): a first push at t = 1e300 was estimated, from a
    gait law 1e300 s in, and only the next push was refused, as a gap."""
    est = reach.Estimator("ucsd-3")
    for t, shown in ((1.8e10, "18000000000"), (1e300, "1e300")):
        with pytest.raises(
            reach.InputError,
            match=rf"t = {shown} s: time {shown} s is not below 18000000000 s \(570 years\)",
        ):
            est.push(t, [0.0, 0.0, 0.0])
    assert est.counters()["samples"] == 0
    # A Unix clock in seconds lies well inside it (warned about as a late start, as in a stream).
    with pytest.warns(UserWarning, match="more than 10 s after the gait's t = 0"):
        est.push(1.7e9, [0.0, 0.0, 0.0])
    assert est.counters()["samples"] == 1


@pytest.mark.parametrize("design", [object(), b"ucsd-3", {"name": object()}])
def test_fish_design_that_is_no_design_names_design(design):
    with pytest.raises(reach.InputError, match="design: expected None, a preset name or a dict"):
        reach.Fish(design)


def test_fish_design_with_nan_is_refused_naming_design():
    with pytest.raises(reach.InputError, match="design: .*finite values .*Out of range float"):
        reach.Fish({"name": "x", "segments": [float("nan")]})


def test_fish_design_dict_errors_do_not_point_into_json_the_user_never_wrote():
    """serde_json's line and column are of the JSON text the package writes from the dict:
    "missing field `name` at line 1 column 16" named a place the user cannot find. The field's
    dotted path is given instead."""
    seg = {"kind": "actuator", "length": 0.3, "elements": 2, "youngs_modulus": 1e6,
           "density": 1000.0, "section": {"shape": "circle", "diameter": 0.1}}
    for design, message in [
        ({"segments": [seg]}, r"^design: missing field `name`$"),
        ({"name": "x", "segments": [dict(seg, elements=2.0**64)]}, r"^design: `segments\[0\]\.elements`: invalid type: floating point .*expected usize$"),
        ({"preset": "paper-sim-5"}, r"^design: unknown field `preset`.*a preset is given by its name: reach\.Fish\(\"paper-sim-5\"\)\)$"),
        # A nested field is named by its dotted path, which nothing else in serde_json's
        # message gives: which segment, which part of it.
        ({"name": "x", "segments": [seg, dict(seg, length="0.3")]}, r"^design: `segments\[1\]\.length`: invalid type: string \"0\.3\", expected f64$"),
        ({"name": "x", "segments": [seg, {k: v for k, v in seg.items() if k != "density"}]}, r"^design: `segments\[1\]`: missing field `density`$"),
        ({"name": "x", "segments": [dict(seg, section={"shape": "circle", "diameter": 0.1, "diamter": 1})]}, r"^design: `segments\[0\]\.section`: unknown field `diamter`, expected `diameter`$"),
        ({"name": "x", "segments": [dict(seg, lenght=0.3)]}, r"^design: `segments\[0\]`: unknown field `lenght`, expected one of"),
    ]:
        with pytest.raises(reach.InputError, match=message) as e:
            reach.Fish(design)
        assert "line 1 column" not in str(e.value)


@pytest.mark.parametrize("value, shown", [(float("nan"), "NaN"), (float("-inf"), "-inf")])
def test_fish_design_with_a_non_finite_value_names_its_key(value, shown):
    """A scenario dict names the field of a NaN; a design dict named only `design` (the JSON
    encoder's "Out of range float values are not JSON compliant")."""
    seg = {"kind": "actuator", "length": 0.3, "elements": 2, "youngs_modulus": 1e6,
           "density": 1000.0, "section": {"shape": "circle", "diameter": 0.1}}
    with pytest.raises(reach.InputError, match=rf"finite values .*: `segments\[1\]\.youngs_modulus` = {shown}$"):
        reach.Fish({"name": "x", "segments": [seg, dict(seg, youngs_modulus=value)]})
    with pytest.raises(reach.InputError, match=rf": `hydro\.water_density` = {shown}$"):
        reach.Fish({"name": "x", "hydro": {"water_density": value}, "segments": [seg]})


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


TRIALS = pathlib.Path(__file__).resolve().parents[2] / "fixtures" / "trials"


def trial_estimator():
    """An estimator for the ucsd-3 trial logs (raw outputs through their calibration)."""
    return reach.Estimator(
        "ucsd-3",
        calibration=TRIALS / "calibration.toml",
        stiffness=TRIALS / "stiffness.toml",
        delay_s=0.1,
    )


def trial_rows(n=72):
    """The first n rows of T2 (A1 at half health): t and the raw outputs, shape (n, 3)."""
    rows = np.genfromtxt(TRIALS / "T2.csv", delimiter=",", names=True, max_rows=n)
    return rows["t"], np.column_stack([rows[f"raw_{i}"] for i in (1, 2, 3)])


def push_all(est, samples):
    """Push (t, z, present) samples; the (hat, sd) after each."""
    return [est.push(t, z, p) for t, z, p in samples]


def test_push_with_z_masked_at_a_row_is_push_with_nan_at_that_row():
    """numpy.ma keeps what a user hid: a masked entry of z is no reading of that sensor, the
    same sample as NaN there, bit for bit; its data (a wrong reading here) is never read."""
    t, raw = trial_rows()
    masked, nan, read = [], [], []
    for k in range(len(t)):
        mask = [False, k % 3 == 1, False]
        hidden = np.where(mask, raw[k] + 0.3, raw[k])
        masked.append((t[k], np.ma.masked_array(hidden, mask=mask), None))
        nan.append((t[k], np.where(mask, np.nan, raw[k]), None))
        read.append((t[k], hidden, None))
    a, b, c = trial_estimator(), trial_estimator(), trial_estimator()
    for (ha, sa), (hb, sb) in zip(push_all(a, masked), push_all(b, nan)):
        assert ha.tobytes() == hb.tobytes() and sa.tobytes() == sb.tobytes(), (ha, hb)
    assert a.counters() == b.counters()
    # The comparison can fail: the masked data read as readings give another estimate.
    hc, sc = push_all(c, read)[-1]
    assert np.max(np.abs(hc - hb)) > 1e-3 or np.max(np.abs(sc - sb)) > 1e-3, (hb, hc)


def test_push_reads_a_sensor_where_present_and_not_masked():
    t, raw = trial_rows(36)
    samples_m, samples_p = [], []
    for k in range(len(t)):
        every_other = k % 2 == 0
        zm = np.ma.masked_array(raw[k] + [0.3, 0, 0], mask=[True, False, False])
        samples_m.append((t[k], zm, [True, True, every_other]))
        samples_p.append((t[k], raw[k], [False, True, every_other]))
    a, b = trial_estimator(), trial_estimator()
    for (ha, sa), (hb, sb) in zip(push_all(a, samples_m), push_all(b, samples_p)):
        assert ha.tobytes() == hb.tobytes() and sa.tobytes() == sb.tobytes(), (ha, hb)
    # A masked entry is absent, so its data may be anything, even where present says True.
    z = np.ma.masked_array([np.inf, *raw[0][1:]], mask=[True, False, False])
    hat, _ = a.push(t[-1] + 1 / 12, z, [True, True, True])
    assert np.all(np.isfinite(hat))
    # Nothing masked: the data, as a plain array.
    c, d = trial_estimator(), trial_estimator()
    hc, _ = c.push(t[0], np.ma.masked_array(raw[0], mask=False))
    hd, _ = d.push(t[0], raw[0])
    assert hc.tobytes() == hd.tobytes()


def test_masked_torques_are_refused_naming_torques():
    """A torque cannot be missing: a masked one is refused, not applied as its hidden data."""
    fish = reach.Fish("ucsd-3")
    bad = np.ma.masked_array([0.1, 5.0, 0.0], mask=[False, True, False])
    with pytest.raises(reach.InputError, match=r"^torques: .*masked at \[1\]"):
        fish.step(bad)
    assert fish.t == 0.0
    np.testing.assert_array_equal(fish.node_positions(), reach.Fish("ucsd-3").node_positions())
    # Nothing masked: the data.
    plain = reach.Fish("ucsd-3")
    fish.step(np.ma.masked_array([0.1, 5.0, 0.0], mask=False))
    plain.step([0.1, 5.0, 0.0])
    np.testing.assert_array_equal(fish.node_positions(), plain.node_positions())


def test_masked_present_and_masked_scenario_values_are_refused_naming_them():
    est = reach.Estimator("ucsd-3")
    present = np.ma.masked_array([True, True, True], mask=[False, False, True])
    with pytest.raises(reach.InputError, match=r"present: .*masked at \[2\]"):
        est.push(0.0, [0.0, 0.0, 0.0], present)
    assert est.counters()["samples"] == 0
    amplitude = np.ma.masked_array(np.full(5, 7.0), mask=[False, True, False, False, False])
    with pytest.raises(reach.InputError, match=r"`gait.amplitude`: a masked array"):
        reach.scenario_toml({"gait": {"amplitude": amplitude}})
    text = reach.scenario_toml({"gait": {"amplitude": np.ma.masked_array(np.full(5, 7.0))}})
    assert "amplitude = [7.0, 7.0, 7.0, 7.0, 7.0]" in text, text


REAL, INT, FLAG = ["abc", None, [0.0]], ["abc", None, 1.5, [1]], ["yes", None, 1, [True]]
PATH = [3, ["T3.csv"]]
# Any log: the arguments are converted before the log is read.
LOG = str(TRIALS / "T3.csv")

# Every public scalar (number, count, flag) and path argument of the package: (callable, name,
# wrong values). `test_every_argument_is_classified` keeps this list complete.
SCALAR_ARGS = [
    ("simulate", "truth_only", lambda v: reach.simulate(truth_only=v), FLAG),
    ("replay", "path", lambda v: reach.replay(v), PATH),
    ("replay", "calibration", lambda v: reach.replay(LOG, calibration=v), PATH),
    ("replay", "stiffness", lambda v: reach.replay(LOG, stiffness=v), PATH),
    ("replay", "delay_s", lambda v: reach.replay(LOG, delay_s=v), REAL),
    ("replay", "skip_bad_rows", lambda v: reach.replay(LOG, skip_bad_rows=v), FLAG),
    ("replay", "keep_body_covariance", lambda v: reach.replay(LOG, keep_body_covariance=v), FLAG),
    ("replay", "no_health_restart", lambda v: reach.replay(LOG, no_health_restart=v), FLAG),
    ("replay", "steps_per_sample", lambda v: reach.replay(LOG, steps_per_sample=v), INT),
    ("Estimator", "layout", lambda v: reach.Estimator(layout=v), [3, ["trial"], b"trial"]),
    ("Estimator", "calibration", lambda v: reach.Estimator(calibration=v), PATH),
    ("Estimator", "stiffness", lambda v: reach.Estimator(stiffness=v), PATH),
    ("Estimator", "delay_s", lambda v: reach.Estimator(delay_s=v), REAL),
    ("Estimator", "keep_body_covariance", lambda v: reach.Estimator(keep_body_covariance=v), FLAG),
    ("Estimator", "no_health_restart", lambda v: reach.Estimator(no_health_restart=v), FLAG),
    ("Estimator", "steps_per_sample", lambda v: reach.Estimator(steps_per_sample=v), INT),
    ("Estimator.push", "t", lambda v: reach.Estimator("ucsd-3").push(v, [0.0] * 3), REAL),
    ("Fish", "dt", lambda v: reach.Fish(dt=v), REAL),
    # None is the scenario's run.duration.
    ("observability", "duration", lambda v: reach.observability(sensor="bend", duration=v), ["abc", [3.0]]),
    ("observability", "skip_s", lambda v: reach.observability(sensor="bend", skip_s=v), REAL),
    ("observability", "delta", lambda v: reach.observability(sensor="bend", delta=v), REAL),
    ("observability", "sensor", lambda v: reach.observability(sensor=v), [3, ["bend"], b"bend"]),
]

# Arguments that are not one scalar: what they take, and how a wrong one is refused, is tested
# above (scenarios, designs, arrays).
NOT_SCALAR = {
    ("simulate", "scenario"),
    ("replay", "scenario"),
    ("scenario_toml", "scenario"),
    ("Estimator", "scenario"),
    ("Estimator.push", "z"),
    ("Estimator.push", "present"),
    ("Fish", "design"),
    ("Fish.step", "torques"),
    # test_reach.py: test_observability_refuses_bad_arguments_naming_them
    ("observability", "scenario"),
    ("observability", "placements"),
    ("observability", "health"),
}


@pytest.mark.parametrize(
    "name, call, value",
    [(n, c, v) for _, n, c, vs in SCALAR_ARGS for v in vs],
    ids=[f"{w}-{n}-{type(v).__name__}" for w, n, _, vs in SCALAR_ARGS for v in vs],
)
def test_a_scalar_argument_of_the_wrong_type_is_named_in_the_message(name, call, value):
    """pyo3's TypeError named the argument in __notes__ only; the message itself must say
    which argument, what it takes and what it got, and stay a TypeError (and an InputError)."""
    with pytest.raises(TypeError) as e:
        call(value)
    msg = str(e.value)
    assert msg.startswith(f"{name}: expected "), msg
    assert msg.endswith(f", got {type(value).__name__}"), msg
    assert isinstance(e.value, reach.InputError) and isinstance(e.value, reach.InputTypeError)


def public_callables():
    """(label, callable) for every public function, constructor and method of the package."""
    for name in reach.__all__:
        obj = getattr(reach, name)
        if isinstance(obj, type) and issubclass(obj, BaseException) or name == "__version__":
            continue
        # A class without a text signature (Run) has no constructor to call from Python.
        if not isinstance(obj, type) or obj.__text_signature__ is not None:
            yield name, obj
        if isinstance(obj, type):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and callable(member):
                    yield f"{name}.{attr}", member


def test_every_argument_is_classified():
    """A new argument must be added to SCALAR_ARGS (and so tested) or to NOT_SCALAR."""
    scalar = {(w, n) for w, n, _, _ in SCALAR_ARGS}
    seen = set()
    for label, f in public_callables():
        for p in inspect.signature(f).parameters.values():
            if p.name not in ("self", "cls"):
                seen.add((label, p.name))
    assert seen, "no signatures found"
    assert seen == scalar | NOT_SCALAR, (seen - scalar - NOT_SCALAR, (scalar | NOT_SCALAR) - seen)


def test_a_scalar_out_of_range_is_an_input_error_naming_it():
    for v in (-1, 0, 2**70):
        with pytest.raises(reach.InputError, match=r"^steps_per_sample: ") as e:
            reach.Estimator(steps_per_sample=v)
        assert not isinstance(e.value, TypeError)
    with pytest.raises(reach.InputError, match=r"^t: out of range \(.*too large"):
        reach.Estimator("ucsd-3").push(10**400, [0.0] * 3)


def test_scalars_take_what_python_and_numpy_call_numbers_and_bools():
    est = reach.Estimator(
        "ucsd-3",
        delay_s=np.float32(0),
        steps_per_sample=np.int64(2),
        keep_body_covariance=np.bool_(True),
    )
    est.push(0, [0.0] * 3)
    est.push(np.float64(1 / 12), [0.0] * 3)
    est.push(np.array(2 / 12), [0.0] * 3)
    assert est.counters()["samples"] == 3
    assert reach.Fish(dt=np.float64(0.02)).dt == pytest.approx(0.02)
    assert reach.Fish(dt=1).dt == 1.0


@pytest.mark.parametrize(
    "present", [["yes", "no", "x"], [2, 0, 1], [np.nan, 0.0, 1.0], np.array([0.5, 1.0, 1.0])]
)
def test_present_that_is_no_bools_is_refused_naming_present(present):
    """numpy's cast to bool made "no", 2, NaN and 0.5 all True: a sensor the user meant absent
    read as present. Only True/False are flags, as for the scalar flags."""
    est = reach.Estimator("ucsd-3")
    with pytest.raises(reach.InputError, match=r"t = 0 s: present: expected True or False") as e:
        est.push(0.0, [0.0, 0.0, 0.0], present)
    assert "dtype" in str(e.value), str(e.value)
    assert est.counters()["samples"] == 0
    # Bools as Python, numpy and a list of numpy's spell them.
    est.push(0.0, [0.0, 0.0, 0.0], [True, False, True])
    est.push(1 / 12, [0.0, 0.0, 0.0], np.array([True, True, False]))
    est.push(2 / 12, [0.0, 0.0, 0.0], [np.bool_(True)] * 3)
    assert est.counters()["samples"] == 3


def test_a_str_that_is_no_unicode_is_an_input_error_naming_the_argument():
    """A lone surrogate (what os.fsdecode makes of undecodable bytes) raised a bare
    UnicodeEncodeError naming nothing, or called a str "no path (got str)"."""
    cases = [
        (lambda: reach.scenario_toml("\ud800"), r"^scenario: a str that is not valid Unicode"),
        (
            lambda: reach.simulate("[run]\nname = '\ud800'\n"),
            r"^scenario: a str that is not valid Unicode",
        ),
        (
            lambda: reach.scenario_toml({"run": {"name": "\ud800"}}),
            r"^<dict>: field `run.name`: a str that is not valid Unicode",
        ),
        (
            lambda: reach.scenario_toml({"\ud800": 1}),
            r"^<dict>: key '\\ud800' is not valid Unicode",
        ),
        (lambda: reach.replay("\ud800.csv"), r"^path: '\\ud800.csv' cannot be a file name"),
        (
            lambda: reach.Estimator(calibration=pathlib.PurePosixPath("\ud800")),
            r"^calibration: PurePosixPath\('\\ud800'\) cannot be a file name",
        ),
        (
            lambda: reach.simulate(pathlib.PurePosixPath("/tmp/\ud800.toml")),
            r"^scenario: PurePosixPath\('/tmp/\\ud800.toml'\) cannot be a file name",
        ),
    ]
    for call, message in cases:
        with pytest.raises(reach.InputError, match=message) as e:
            call()
        assert not isinstance(e.value, (UnicodeError, TypeError)), repr(e.value)


@pytest.mark.parametrize("text", ["", "   "])
def test_an_empty_scenario_string_is_refused_naming_scenario(text):
    """Read as a path, "" was refused as the file `` (": cannot read: No such file")."""
    with pytest.raises(reach.InputError, match=r"^scenario: .* is neither a path nor TOML text"):
        reach.simulate(text)
    with pytest.raises(reach.InputError, match=r"^scenario: .* is neither a path nor TOML text"):
        reach.Estimator(text)


def test_a_first_push_long_after_the_gaits_origin_warns_like_reach_stream():
    """`reach stream` warns of a log that starts past the longest gap after t = 0 (the gait law
    then far in, its ramp over); the first push is that row and said nothing."""
    est = reach.Estimator("ucsd-3")
    with pytest.warns(UserWarning, match=r"starts at t = 100 s, more than 10 s after the gait"):
        est.push(100.0, [0.0, 0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est.push(100.1, [0.0, 0.0, 0.0])
        reach.Estimator("ucsd-3").push(1.0, [0.0, 0.0, 0.0])


def test_extreme_numbers_in_messages_are_printed_as_the_estimator_prints_them():
    """Rust's `{}` printed 1e300 with all 301 digits (reach::error::Num is the project's form)."""
    cases = [
        (
            lambda: reach.Estimator("ucsd-3").push(1e300, [0.0, 0.0]),
            r"^push at t = 1e300 s: z has 2",
        ),
        (lambda: reach.Estimator(delay_s=1e300), r"^delay_s: .*, got 1e300$"),
        (lambda: reach.Fish(dt=1e300), r"^dt = 1e300 s: needs more than 1e9 sub-steps"),
        (
            lambda: reach.simulate({"run": {"duration": 0.1, "dt": 1e-300}}),
            r"field `run.duration`: 0.1 s at dt = 1e-300 s is 1e299 steps",
        ),
    ]
    for call, message in cases:
        with pytest.raises(reach.InputError, match=message) as e:
            call()
        assert len(str(e.value)) < 300, str(e.value)


def actuator_segment(elements, youngs_modulus, diameter):
    """A 0.2 m actuator segment of a round section, for a Fish design."""
    return {
        "kind": "actuator",
        "length": 0.2,
        "elements": elements,
        "youngs_modulus": youngs_modulus,
        "density": 1000.0,
        "section": {"shape": "circle", "diameter": diameter},
    }


def test_a_design_too_stiff_for_the_step_names_the_design_not_only_dt():
    """dt = 0.01 is no bad step; the design that needs 1e9 sub-steps in it is the cause."""
    seg = actuator_segment(elements=4, youngs_modulus=1e300, diameter=0.1)
    with pytest.raises(reach.InputError, match=r"^dt = 0.01 s: .*check the design's material"):
        reach.Fish({"name": "stiff", "segments": [seg]})


def test_a_calibration_for_a_log_of_angles_is_refused(tmp_path):
    """A log of bend angles has no raw outputs to calibrate: `calibration=` used to be ignored
    while the summary named it as applied; it is refused with the CLI's message, and the same
    log replays without it."""
    log = tmp_path / "angles.csv"
    rows = ["t,bend_1,bend_2,bend_3"] + [f"{k / 12!r},0,0,0" for k in range(40)]
    log.write_text("\n".join(rows) + "\n")
    with pytest.raises(reach.InputError, match=r"angles\.csv: its header has bend_i columns"):
        reach.replay(log, calibration=TRIALS / "calibration.toml")
    run = reach.replay(log)
    assert len(run.estimate["t"]) == 40


def test_a_bool_or_bytes_where_numbers_belong_is_refused_not_read_as_1():
    """numpy made a float array of [0.01, True] (True as 1 rad), the conversion read bytes as
    a list of ints (b"\\x01\\x02" as 1 and 2 rad), and t=True was a sample at 1 s: each now
    refused, naming the argument, as a bool array already was."""
    est = reach.Estimator("ucsd-3")
    for z, what in [
        ([0.01, True, 0.02], r"a bool at \[1\]"),
        ((0.01, 0.0, np.bool_(False)), r"a bool at \[2\]"),
        (b"\x01\x02\x03", "got bytes"),
        (bytearray(3), "got bytearray"),
    ]:
        with pytest.raises(reach.InputError, match=r"z: expected real numbers .*" + what):
            est.push(0.0, z)
    for t in [True, np.bool_(False), np.array(True)]:
        with pytest.raises(reach.InputTypeError, match="t: expected a real number"):
            est.push(t, [0.0] * 3)
    assert est.counters()["samples"] == 0
    with pytest.raises(reach.InputTypeError, match="dt: expected a real number, got bool"):
        reach.Fish(dt=True)
    with pytest.raises(reach.InputTypeError, match="steps_per_sample: expected an integer"):
        reach.Estimator("ucsd-3", steps_per_sample=True)
    fish = reach.Fish("ucsd-3")
    with pytest.raises(reach.InputError, match=r"torques: .*a bool at \[0\]"):
        fish.step([True, 0.0, 0.0])
    assert fish.t == 0.0
    # Numbers in a list, tuple or memoryview still convert.
    est.push(0.0, [0.0, 1, np.float32(0.5)])
    est.push(1 / 12, memoryview(np.zeros(3)))
    assert est.counters()["samples"] == 2


def test_a_fish_step_below_a_nanosecond_is_refused():
    """Fish(dt=1e-300) was accepted, and no step moved a coordinate of the body by one bit: the
    estimator's shortest step (reach::config::MIN_DT, 1e-9 s) bounds it as it bounds a
    scenario's run.dt, and a nanosecond itself is a step."""
    for dt in [1e-300, 5e-324, 1e-10]:
        with pytest.raises(reach.InputError, match=r"^dt: .* is shorter than the shortest step, 1e-9 s"):
            reach.Fish(dt=dt)
    fish = reach.Fish(dt=1e-9)
    assert fish.step([0.0] * fish.n_actuators) == pytest.approx(1e-9)
    with pytest.raises(reach.InputError, match=r"field `run.dt`: 1e-300 s is shorter"):
        reach.simulate({"run": {"duration": 1e-300, "dt": 1e-300}})


def test_noise_and_health_bounds_beyond_their_range_are_refused_as_in_the_cli():
    """A variance of 1e-300 (below a double's resolution over the sensor's range) and health
    bounds of ±1e300 were accepted; the scenario refuses them for Python as for the CLI."""
    bend = {"kind": "bend", "actuators": [1, 2, 3, 4, 5]}
    cases = [
        ({"sensors": [{**bend, "covariance": [1e-300]}]}, r"sensors\[0\].covariance`: component 0"),
        (
            {"sensors": [{**bend, "filter_covariance": [1e-300]}]},
            r"sensors\[0\].filter_covariance`: component 0",
        ),
        ({"filter": {"health_bounds": [-1e300, 1e300]}}, r"filter.health_bounds`: .* beyond ±10"),
    ]
    for scenario, message in cases:
        with pytest.raises(reach.InputError, match=message):
            reach.simulate({"run": {"duration": 0.1}, **scenario})


def test_a_frozen_health_and_a_gait_of_no_torque_or_frequency_are_refused_as_in_the_cli():
    """Found by the fourth sweep: no health variance at all (the estimate stayed at its initial
    value), and gaits whose torque or frequency is a subnormal number, or whose torque bends an
    actuator beyond a full turn, ran (the last until the truth blew up)."""
    cases = [
        ({"filter": {"p0_health_sd": 0.0, "q_health_sd": 0.0}}, r"filter.q_health_sd`: is 0"),
        ({"gait": {"c_a": 5e-324}}, r"field `gait`: drives no measurable torque"),
        ({"gait": {"omega": 5e-324}}, r"field `gait.omega`: .* so small that the wave turns"),
        ({"gait": {"c_a": 1e300}}, r"field `gait.c_a`: bends A1 by 3e299 rad"),
    ]
    for scenario, message in cases:
        with pytest.raises(reach.InputError, match=message):
            reach.simulate({"run": {"duration": 0.1}, **scenario})
        with pytest.raises(reach.InputError, match=message):
            reach.Estimator({"run": {"duration": 0.1}, **scenario})


def test_an_infinite_or_uncalibratable_reading_is_refused_as_in_a_log():
    """push(t, [inf, ...]) and, with a calibration, a raw output it maps to no finite angle
    (1e200) were taken for missing readings, even marked present, where `reach stream` refuses
    the row. They are refused naming z[i]; NaN and masked entries stay missing readings."""
    est = reach.Estimator("ucsd-3")
    for z in ([np.inf, 0.0, 0.0], [0.0, 0.0, -np.inf]):
        with pytest.raises(reach.InputError, match=r"^push at t = 0 s: z\[\d\] = -?inf is not finite"):
            est.push(0.0, z)
    assert est.counters()["samples"] == 0
    est.push(0.0, [np.nan, 0.0, 0.0])
    est.push(1 / 12, np.ma.masked_array([np.inf, 0.0, 0.0], mask=[True, False, False]))
    est.push(2 / 12, [np.inf, 0.0, 0.0], [False, True, True])
    cal = reach.Estimator("ucsd-3", calibration=TRIALS / "calibration.toml")
    for present in (None, [True] * 3):
        with pytest.raises(
            reach.InputError,
            match=r"z\[0\]: 1e200 gives no finite angle through the calibration's sensor\[0\]",
        ):
            cal.push(0.0, [1e200, 1.5, 1.5], present)
    assert cal.counters()["samples"] == 0
    cal.push(0.0, [1.5, 1.5, 1.5])


def test_simulate_warns_as_the_cli_of_events_that_never_happen_and_sensors_never_read():
    """`reach simulate` warns of a health event at or after the run's end and of a measurement
    that got no sample (`rate = 1e-300`); reach.simulate ran both silently. It now gives the
    CLI's text through warnings.warn (times printed short: 1e300, not 301 digits)."""
    with pytest.warns(UserWarning, match=r"health\[0\] \(A1 at t = 1e300 s\) is at or after the run's end \(0.2 s\)"):
        reach.simulate({"run": {"duration": 0.2}, "health": [{"actuator": 1, "time": 1e300, "value": 0.5}]})
    sensors = [{"kind": "bend", "actuators": [1, 2, 3, 4, 5]}, {"kind": "gps", "rate": 1e-300}]
    with pytest.warns(UserWarning, match=r"measurement\(s\) gps_x, gps_y got no sample in the 0.2 s run"):
        reach.simulate({"run": {"duration": 0.2}, "health": [], "sensors": sensors})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reach.simulate({"run": {"duration": 0.2}, "health": []})


def test_simulate_warns_as_the_cli_of_a_duration_between_steps():
    """A `run.duration` of 0.015 s at dt 0.01 s ran 2 steps, to 0.02 s, without a word; it is
    warned about as `reach simulate` warns (tests/simulate.rs), and a whole number of steps is
    not."""
    with pytest.warns(UserWarning, match=r"run.duration 0.015 s is 1.5 steps of run.dt = 0.01 s, not a whole number: the run takes 2 steps, to t = 0.02 s"):
        run = reach.simulate({"run": {"duration": 0.015}, "health": []})
    assert run.estimate["t"][-1] == pytest.approx(0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reach.simulate({"run": {"duration": 0.02}, "health": []})


def test_replay_warns_as_the_cli_of_a_log_starting_far_past_the_gaits_start(tmp_path):
    """`reach replay` warns of a log whose first sample lies more than 10 s after the gait's
    t = 0 (Estimator.push too); reach.replay ran it silently."""
    rows = (TRIALS / "T1.csv").read_text().splitlines()
    shifted = [rows[0]] + [
        ",".join([repr(float(r.split(",")[0]) + 1000.0)] + r.split(",")[1:]) for r in rows[1:60]
    ]
    log = tmp_path / "late.csv"
    log.write_text("\n".join(shifted) + "\n")
    with pytest.warns(UserWarning, match=r"late\.csv: warning: the log starts at t = 1000 s"):
        reach.replay(log, calibration=TRIALS / "calibration.toml")
    # The log as recorded, with the lab options the README gives it (without them the filter
    # diverges once, which is warned about too).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reach.replay(
            TRIALS / "T1.csv",
            calibration=TRIALS / "calibration.toml",
            stiffness=TRIALS / "stiffness.toml",
            delay_s=0.1,
        )


def test_pushes_at_another_rate_are_refused_and_gaps_warned_as_in_a_stream():
    """Pushes 1 s apart into the 12 Hz lab estimator ran as 11-sample gaps, silently, where
    `reach stream` refuses a log whose first 20 intervals are not run.dt and warns of gaps of
    five periods or more. The refused push leaves the estimator unchanged; a missing sample or
    two is no other rate."""
    est = reach.Estimator("ucsd-3")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(20):
            est.push(float(k), [0.1, 0.1, 0.1])
    with pytest.raises(
        reach.InputError,
        match=r"^push at t = 20 s: the first 20 sample intervals: sample period 1 s differs "
        r"from the scenario's run\.dt = 0\.0833333333333 s",
    ):
        est.push(20.0, [0.1, 0.1, 0.1])
    assert est.counters()["samples"] == 20
    est = reach.Estimator("ucsd-3")
    times = [k / 12 for k in range(4)] + [9 / 12] + [k / 12 for k in range(10, 30)]
    with pytest.warns(UserWarning, match=r"Estimator\.push: warning: a gap of 0\.500 s \(6 sample periods\) before t = 0\.75 s"):
        for t in times:
            est.push(t, [0.1, 0.1, 0.1])
    assert est.counters()["samples"] == len(times)


def test_pushes_of_sensors_slower_than_the_step_are_their_own_clock():
    """A robot whose bend sensors all read at 20 Hz on a 0.01 s step pushes a sample every
    0.05 s: the twentieth push was refused ("sample period 0.05 s differs from the scenario's
    run.dt") and each was a five-period gap. Now it is accepted without a warning and counts
    no gap, and the same pushes into a robot whose sensors read every step are still refused."""
    slow = "[run]\nduration = 2.0\n[[sensors]]\nkind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\nrate = 20.0\n"
    est = reach.Estimator(slow)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(1, 31):
            est.push(0.05 * k, [0.01] * 5)
    assert est.counters()["samples"] == 30
    assert est.counters()["gap_samples"] == 0
    est = reach.Estimator(slow.replace("rate = 20.0\n", ""))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(reach.InputError, match=r"sample period 0\.05 s differs"):
            for k in range(1, 31):
                est.push(0.05 * k, [0.01] * 5)


def test_a_fish_design_beyond_the_truths_element_bound_is_refused_before_it_is_built():
    """A design of 8000 elements raised a PanicException allocating 4.6 GB for the model's
    dense matrices (each segment allowed 100 000); a scenario's truth is bounded at 1000
    elements in all, and so is a Fish now."""
    seg = actuator_segment(elements=8000, youngs_modulus=1e5, diameter=0.05)
    with pytest.raises(reach.InputError, match=r"^design: 8000 elements in all, at most 1000"):
        reach.Fish({"name": "fine", "segments": [seg]})
    with pytest.raises(reach.InputError, match=r"^design: 1001 elements in all"):
        reach.Fish({"name": "fine", "segments": [{**seg, "elements": 1000}, {**seg, "elements": 1}]})


def test_a_push_across_the_calibration_curves_turning_point_is_refused_as_the_log_is(tmp_path):
    """`reach replay` refuses the log whose raw outputs cross a calibration curve's turning
    point at its line 8; `Estimator.push` refused nothing and estimated from folded angles. The
    same rows pushed one by one: the seventh (line 8) is refused, naming the first push's
    side, and a refused push changes nothing: the next row on the first side is taken."""
    cal = (TRIALS / "calibration.toml").read_text()
    folded = tmp_path / "folded.toml"
    folded.write_text(cal.replace("c1 = 0.12291413283779119", "c1 = -0.176"))
    rows = [line.split(",") for line in (TRIALS / "T1.csv").read_text().splitlines()[1:]]
    est = reach.Estimator("ucsd-3", calibration=folded, delay_s=0.1)
    for r in rows[:6]:
        est.push(float(r[0]), [float(v) for v in r[1:4]])
    with pytest.raises(reach.InputError, match=r"raw_1: .* turning point .*\(push 1\)"):
        est.push(float(rows[6][0]), [float(v) for v in rows[6][1:4]])
    assert est.counters()["samples"] == 6
    raw = [float(v) for v in rows[5][1:4]]
    est.push(float(rows[6][0]), raw)
    assert est.counters()["samples"] == 7


def test_replay_refuses_a_folded_calibration_and_a_restarted_clock_as_the_cli(tmp_path):
    """Found by the fourth sweep: a calibration curve turning inside the log's outputs, and (with
    skip_bad_rows) a log appended to itself, replayed without a word."""
    cal = (TRIALS / "calibration.toml").read_text()
    folded = tmp_path / "folded.toml"
    folded.write_text(cal.replace("c1 = 0.12291413283779119", "c1 = -0.176"))
    with pytest.raises(reach.InputError, match=r"line 8: column raw_1: .* turning point"):
        reach.replay(TRIALS / "T1.csv", calibration=folded, delay_s=0.1)
    text = (TRIALS / "T1.csv").read_text()
    twice = tmp_path / "twice.csv"
    twice.write_text(text + text)
    with pytest.raises(reach.InputError, match=r"line 292: column t: the time goes back .* split the log at line 292"):
        reach.replay(
            twice, calibration=TRIALS / "calibration.toml", delay_s=0.1, skip_bad_rows=True
        )


def test_a_bad_health_noise_section_is_refused_naming_its_key_in_simulate_and_estimator():
    """Sixth sweep (2026-12-25): `[health_noise]` reaches Python through the CLI's parser; a
    min_sd whose square underflows to 0 (a closed random walk, as min_sd = 0) was accepted."""
    cases = [
        ({"adaptive": True, "min_sd": 1e-200, "max_sd": 1e-200}, r"health_noise.min_sd`: 1e-200"),
        ({"adaptive": True, "min_sd": -0.0}, r"health_noise.min_sd`: must be a positive"),
        ({"adaptive": True, "memory": float("nan")}, r"health_noise.memory`: must lie"),
        ({"adaptive": True, "max_sd": float("inf")}, r"health_noise.max_sd`: must lie"),
        ({"adaptive": 1}, r"expected a boolean"),
    ]
    for section, message in cases:
        scenario = {"run": {"duration": 0.1}, "health_noise": section}
        with pytest.raises(reach.InputError, match=message):
            reach.simulate(scenario)
        with pytest.raises(reach.InputError, match=message):
            reach.Estimator(scenario)
    est = reach.Estimator({"health_noise": {"adaptive": np.bool_(True), "memory": np.float32(0.9)}})
    health, sd = est.push(0.0, np.zeros(est.n_sensors))
    assert health.shape == sd.shape == (est.n_sensors,)


def test_estimator_layout_refusals():
    """The layout argument and the measurements layout's samples are checked as `reach stream`
    checks a table of measurement columns; a refused push leaves the estimator as it was."""
    imu = "fixtures/scenarios/imu-linear.toml"
    root = pathlib.Path(__file__).resolve().parents[2]
    imu = str(root / imu)
    with pytest.raises(reach.InputError, match=r"trial log carries bend sensors only.*layout=\"measurements\""):
        reach.Estimator(imu, layout="trial")
    with pytest.raises(reach.InputError, match=r'layout: must be "trial".*got "table"'):
        reach.Estimator(imu, layout="table")
    with pytest.raises(reach.InputTypeError, match=r"layout: expected a str"):
        reach.Estimator(imu, layout=1)
    with pytest.raises(reach.InputError, match=r"calibration: the measurements layout holds angles"):
        reach.Estimator(imu, calibration=root / "fixtures" / "trials" / "calibration.toml")
    est = reach.Estimator(imu)
    z = np.zeros(15)
    est.push(0.0, z)
    with pytest.raises(reach.InputError, match=r"z has 5 values, the scenario has 15 measurement rows"):
        est.push(0.01, np.zeros(5))
    bad = z.copy()
    bad[4] = 1e300  # imu_2_ay
    with pytest.raises(reach.InputError, match=r"z\[4\] \(imu_2_ay\): an acceleration of 1e300"):
        est.push(0.01, bad)
    bad = z.copy()
    bad[2] = np.inf
    with pytest.raises(reach.InputError, match=r"z\[2\] = inf is not finite"):
        est.push(0.01, bad)
    assert est.counters()["samples"] == 1
    # a missing reading is NaN or present=False, as in the trial layout
    nan = z.copy()
    nan[:3] = np.nan
    est.push(0.01, nan)
    est.push(0.02, z, np.arange(15) % 2 == 0)
    assert est.counters()["samples"] == 3


@pytest.mark.parametrize("section", ["consistency", "alarm", "health_change"])
def test_a_test_alpha_a_double_cannot_tell_from_0_is_refused_in_simulate_and_estimator(section):
    """Sweep 13: at alpha = 1e-17, 1 - alpha is 1 to a double, so the consistency test passed
    every window and no alarm was raised; the estimator built from the same dict refuses it."""
    scenario = {"run": {"duration": 0.1}, section: {"alpha": 1e-17}}
    message = rf"field `{section}.alpha`: 1e-17 is below 1e-12"
    with pytest.raises(reach.InputError, match=message):
        reach.simulate(scenario)
    with pytest.raises(reach.InputError, match=message):
        reach.Estimator(scenario)
    reach.Estimator({**scenario, section: {"alpha": 1e-12}})
