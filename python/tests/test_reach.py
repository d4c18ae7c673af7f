"""The Python package against the `reach` command: the same numbers, the same messages.

Every comparison is against the CLI run on the same input: the CLI prints floats in their
shortest round-trip form, so equal computations parse back to the same doubles and the
tolerance (1e-12, the issue's) only absorbs nothing but printing.
"""

import csv
import io
import json
import pathlib
import subprocess
import sys
import warnings

import numpy as np
import pytest

import reach

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - CI runs 3.11
    tomllib = None

TOL = 1e-12


def read_csv(path_or_text):
    """A CSV as {column: list of str}."""
    text = path_or_text if isinstance(path_or_text, str) else path_or_text.read_text()
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    return {name: [r[j] for r in body] for j, name in enumerate(header)}


def as_floats(cells):
    return np.array([float(c) if c != "" else np.nan for c in cells])


def short_default(duration=2.0):
    """The embedded default scenario as a dict, shortened (A1 still fails at 1 s)."""
    if tomllib is None:
        pytest.skip("tomllib needs Python 3.11")
    d = tomllib.loads(reach.scenario_toml("default"))
    d["run"]["duration"] = duration
    return d


def test_simulate_from_dict_equals_reach_simulate(tmp_path, reach_bin):
    d = short_default()
    run = reach.simulate(d)
    # The same scenario through the CLI: its TOML text, `reach simulate --config`.
    cfg = tmp_path / "short.toml"
    cfg.write_text(reach.scenario_toml(d))
    out = tmp_path / "out"
    subprocess.run(
        [reach_bin, "simulate", "--config", str(cfg), "--out", str(out), "--quiet", "--timing"],
        check=True,
    )
    for name, table in [
        ("truth", run.truth),
        ("measurements", run.measurements),
        ("estimate", run.estimate),
    ]:
        cli = read_csv(out / f"{name}.csv")
        assert list(table) == list(cli), f"{name}.csv columns"
        for col, cells in cli.items():
            if col == "verdict":
                assert table[col] == cells
                continue
            mine = table[col]
            assert isinstance(mine, np.ndarray) and mine.dtype == np.float64, col
            theirs = as_floats(cells)
            assert np.array_equal(np.isnan(mine), np.isnan(theirs)), f"{name}.{col} gaps"
            ok = ~np.isnan(theirs)
            assert np.max(np.abs(mine[ok] - theirs[ok]), initial=0.0) <= TOL, f"{name}.{col}"
    summary = json.loads((out / "summary.json").read_text())
    assert set(run.summary) == set(summary)
    # The wall-clock figures are timing.json's (written with --timing), never the summary's.
    assert not {"rtf", "wall_time_s", "filter_time_s", "filter_stages_s"} & set(run.summary)
    assert set(run.timing) == {"wall_time_s", "filter_time_s", "rtf", "filter_stages_s"}
    assert set(json.loads((out / "timing.json").read_text())) == set(run.timing)
    assert run.timing["rtf"] > 0 and run.timing["filter_stages_s"]["predicts"] == 200
    for key in ["scenario_sha256", "rating", "rms", "consistency_fraction", "duration_s"]:
        assert run.summary[key] == summary[key], key
    # Rows on the scenario grid, t = 0..2 s at 0.01 s (both ends).
    t = run.estimate["t"]
    assert len(t) == 201 and np.allclose(np.diff(t), 0.01)
    # A1 fails to 0 at 1 s: one second later its estimate is well below the healthy four.
    h = run.health()
    assert h.shape == (201, 5)
    assert h[-1, 0] < 0.5 < h[-1, 1:].min(), h[-1]
    assert np.all(run.health_sd() > 0)


def test_simulate_truth_only_has_no_estimate():
    run = reach.simulate(short_default(0.5), truth_only=True)
    assert run.estimate is None and run.health() is None
    assert len(run.truth["t"]) == 51
    assert np.all(np.isfinite(run.truth["head_x"]))


def stream_rows(reach_bin, log, args):
    """`reach stream ARGS < log` as (t, health_hat, health_sd) arrays."""
    with open(log) as f:
        p = subprocess.run(
            [reach_bin, "stream", *args, "--quiet"],
            stdin=f,
            capture_output=True,
            text=True,
            check=True,
        )
    out = read_csv(p.stdout)
    n = sum(1 for c in out if c.startswith("health_hat_"))
    hat = np.column_stack([as_floats(out[f"health_hat_{i}"]) for i in range(1, n + 1)])
    sd = np.column_stack([as_floats(out[f"health_sd_{i}"]) for i in range(1, n + 1)])
    return as_floats(out["t"]), hat, sd


def test_estimator_push_equals_reach_stream(reach_bin, trials):
    log = trials / "T2.csv"
    cal, stiff = trials / "calibration.toml", trials / "stiffness.toml"
    t_cli, hat_cli, sd_cli = stream_rows(
        reach_bin,
        log,
        ["--calibration", str(cal), "--stiffness", str(stiff), "--delay-s", "0.1"],
    )
    est = reach.Estimator("ucsd-3", calibration=cal, stiffness=str(stiff), delay_s=0.1)
    assert est.n_sensors == 3
    rows = read_csv(log)
    t = as_floats(rows["t"])
    raw = np.column_stack([as_floats(rows[f"raw_{i}"]) for i in (1, 2, 3)])
    assert len(t) == len(t_cli) == 289
    np.testing.assert_array_equal(t, t_cli)
    for k in range(len(t)):
        hat, sd = est.push(t[k], raw[k], np.ones(3, dtype=bool))
        assert hat.shape == sd.shape == (3,)
        assert np.max(np.abs(hat - hat_cli[k])) <= TOL, (k, hat, hat_cli[k])
        assert np.max(np.abs(sd - sd_cli[k])) <= TOL, (k, sd, sd_cli[k])
    e = est.estimate()
    assert e["t"] == t[-1] and e["verdict"] in {"consistent", "biased", "conservative", ""}
    # T2 is A1 at half health: the estimate ends nearer 0.5 than 1 for A1 and near 1 for A2.
    assert abs(hat[0] - 0.5) < 0.25 and abs(hat[1] - 1.0) < 0.25, hat


def scenario_file(name, duration):
    """fixtures/scenarios/NAME as a dict, shortened."""
    if tomllib is None:
        pytest.skip("tomllib needs Python 3.11")
    root = pathlib.Path(__file__).resolve().parents[2]
    d = tomllib.loads((root / "fixtures" / "scenarios" / name).read_text())
    d["run"]["duration"] = duration
    return d


@pytest.mark.parametrize("name", ["imu-linear.toml", "gps-linear.toml"])
def test_estimator_takes_imu_and_gps_measurements(tmp_path, reach_bin, name):
    """An IMU or GPS robot is pushed as a table of measurement columns (a trial log carries bend
    sensors only), and gets the numbers of `reach simulate` and of `reach stream` of the same
    table: one estimator."""
    d = scenario_file(name, 2.0)
    run = reach.simulate(d)
    est = reach.Estimator(d)
    assert est.layout == "measurements"
    names = est.measurement_names
    assert names == [c for c in run.measurements if c != "t"]
    assert est.n_sensors == len(names) == (15 if name.startswith("imu") else 2)
    t = run.measurements["t"]
    z = np.column_stack([run.measurements[c] for c in names])
    n = 5
    hats = np.array([est.push(t[k], z[k])[0] for k in range(len(t))])
    sim = np.column_stack([run.estimate[f"health_hat_{i}"] for i in range(1, n + 1)])
    np.testing.assert_array_equal(hats, sim)
    # `reach stream` of the same table, with the same scenario
    cfg = tmp_path / "s.toml"
    cfg.write_text(reach.scenario_toml(d))
    table = tmp_path / "m.csv"
    with open(table, "w") as f:
        f.write(",".join(["t", *names]) + "\n")
        for k in range(len(t)):
            cells = ["" if np.isnan(v) else repr(float(v)) for v in z[k]]
            f.write(",".join([repr(float(t[k])), *cells]) + "\n")
    t_cli, hat_cli, _ = stream_rows(reach_bin, table, ["--config", str(cfg)])
    np.testing.assert_array_equal(t_cli, t)
    assert np.max(np.abs(hats - hat_cli)) <= TOL


def test_estimator_warns_of_gps_fixes_in_another_frame():
    """`reach stream`'s warning of a GPS log in another frame (fixes a body length and more from
    the origin where the model's fish starts) is a UserWarning of `push`, once; the same fixes
    in the model's frame give none."""
    d = scenario_file("gps-linear.toml", 2.0)
    run = reach.simulate(d)
    names = reach.Estimator(d).measurement_names
    t = run.measurements["t"]
    z = np.column_stack([run.measurements[c] for c in names])
    for shift, warns in [((0.0, 0.0), 0), ((3.0, -2.0), 1)]:
        est = reach.Estimator(d)
        moved = z + np.array(shift)
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            for k in range(len(t)):
                est.push(t[k], moved[k])
        frame = [w for w in seen if "world frame" in str(w.message)]
        assert len(frame) == warns, [str(w.message) for w in seen]
        if warns:
            assert issubclass(frame[0].category, UserWarning)
            assert "Estimator.push: warning: the GPS fixes of the first 1 s" in str(frame[0].message)


def test_bend_sensors_read_as_measurements_equal_the_trial_layout():
    """The two layouts are two spellings of one sample: on bend sensors on every actuator they
    give the same estimate to the bit."""
    d = short_default(1.5)
    run = reach.simulate(d)
    trial, table = reach.Estimator(d), reach.Estimator(d, layout="measurements")
    assert (trial.layout, table.layout) == ("trial", "measurements")
    assert trial.measurement_names == table.measurement_names == [f"bend_{i}" for i in range(1, 6)]
    t = run.measurements["t"]
    z = np.column_stack([run.measurements[f"bend_{i}"] for i in range(1, 6)])
    for k in range(len(t)):
        a, b = trial.push(t[k], z[k]), table.push(t[k], z[k])
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    assert abs(a[0][0]) < 0.5  # A1 failed at 1 s


def test_replay_equals_the_estimator(trials):
    log = trials / "T2.csv"
    cal, stiff = trials / "calibration.toml", trials / "stiffness.toml"
    run = reach.replay(log, calibration=cal, stiffness=stiff, delay_s=0.1)
    assert run.truth is None
    est = reach.Estimator("ucsd-3", calibration=cal, stiffness=stiff, delay_s=0.1)
    rows = read_csv(log)
    raw = np.column_stack([as_floats(rows[f"raw_{i}"]) for i in (1, 2, 3)])
    for k, tk in enumerate(as_floats(rows["t"])):
        hat, _ = est.push(tk, raw[k])
    np.testing.assert_allclose(run.health()[-1], hat, rtol=0, atol=TOL)
    assert run.summary["rows"] == 289 and run.summary["command"] == "replay"


def test_replay_reads_mcap_like_reach_replay(tmp_path, reach_bin):
    """`reach.replay` reads what `reach replay` reads: simulate's run.mcap (with the scenario it
    recorded) gives the CLI's estimates of the same file and those of measurements.csv."""
    out = tmp_path / "sim"
    subprocess.run(
        [reach_bin, "simulate", "--duration", "2", "--out", str(out), "--quiet"], check=True
    )
    cli = tmp_path / "cli"
    subprocess.run(
        [reach_bin, "replay", str(out / "run.mcap"), "--out", str(cli), "--quiet"], check=True
    )
    from_mcap = reach.replay(out / "run.mcap")
    from_csv = reach.replay(out / "measurements.csv")
    expected = read_csv(cli / "estimate.csv")
    assert len(from_mcap.estimate["t"]) == len(expected["t"]) > 100
    for col in [c for c in expected if c.startswith("health_")]:
        np.testing.assert_allclose(from_mcap.estimate[col], as_floats(expected[col]), rtol=0, atol=TOL)
        np.testing.assert_allclose(from_csv.estimate[col], from_mcap.estimate[col], rtol=0, atol=TOL)


def test_head_covariance_is_the_filters_and_grows_where_nothing_measures_position(trials):
    """`Estimator.head_covariance()` is a symmetric positive-semidefinite 2 x 2 block in m².
    With the lab scenario's modal reset after every sample it is the reset's, drawn from one
    elastic mode, so near-singular (and 0 where the mode leaves the head still). Kept across samples
    (`keep_body_covariance`) it is the filter's own, and it grows: bend sensors measure shape,
    not where the fish is, and bends and the body's dynamics are the same after any
    translation, so no update reins the head's position in while the process noise spreads it
    (measured: 6.9e-9 m² at the first sample of T2, 4.0e-3 m² at its last)."""
    log = trials / "T2.csv"
    rows = read_csv(log)
    t = as_floats(rows["t"])
    raw = np.column_stack([as_floats(rows[f"raw_{i}"]) for i in (1, 2, 3)])
    traces = {}
    for keep in (False, True):
        est = reach.Estimator(
            "ucsd-3",
            calibration=trials / "calibration.toml",
            delay_s=0.1,
            keep_body_covariance=keep,
        )
        traces[keep] = []
        for k in range(len(t)):
            est.push(t[k], raw[k], np.ones(3, dtype=bool))
            c = est.head_covariance()
            assert c.shape == (2, 2) and c[0, 1] == c[1, 0], (keep, k, c)
            w = np.linalg.eigvalsh(c)
            assert np.all(np.isfinite(w)) and w[0] >= -1e-9 * max(w[1], 1e-300), (keep, k, c)
            traces[keep].append(np.trace(c))
    grow = traces[True]
    assert grow[-1] > 1e4 * grow[0], (grow[0], grow[-1])


def test_estimator_refuses_bad_samples_and_stays_usable():
    est = reach.Estimator("ucsd-3")
    est.push(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(reach.InputError, match="z has 2 values"):
        est.push(0.1, [0.0, 0.0])
    with pytest.raises(reach.InputError, match="t = 0"):
        est.push(0.0, [0.0, 0.0, 0.0])  # time not increasing
    with pytest.raises(reach.InputError, match="not finite"):
        est.push(0.1, [np.nan, 0.0, 0.0], [True, True, True])
    # A missing reading is not an error; the refused samples left the estimator unchanged.
    hat, sd = est.push(1 / 12, [np.nan, 0.0, 0.0], [False, True, True])
    assert np.all(np.isfinite(hat)) and np.all(sd > 0)


def test_skipped_filter_steps_warn_like_the_cli(tmp_path, trials):
    """A modal-rate prior of 1e4 rad/s puts sigma points where the lab fish's model cannot
    step, so every step fails even after the recovery: the replay completes, with the CLI's
    stderr warning as a Python warning."""
    text = reach.scenario_toml("ucsd-3")
    assert "\np0_angular_rate_sd = 0.1 " in text
    wild = tmp_path / "wild.toml"
    wild.write_text(text.replace("\np0_angular_rate_sd = 0.1 ", "\np0_angular_rate_sd = 1e4 "))
    log = tmp_path / "short.csv"
    log.write_text("\n".join((trials / "T1.csv").read_text().splitlines()[:41]) + "\n")
    with pytest.warns(UserWarning, match="skipped"):
        run = reach.replay(log, wild, calibration=trials / "calibration.toml")
    assert run.summary["skipped_steps"] > 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reach.replay(log, calibration=trials / "calibration.toml")


def test_a_filter_that_diverged_warns_like_the_cli(tmp_path):
    """The GPS-only fixture's filter, with its model at the fish's own material damping
    (1e-4 s, not the positions-only default's larger one), recovers twice late in its
    deterministic run (a runaway covariance after an update at 9.25 s, then a non-finite
    prediction): `simulate` warns with the count, as `reach simulate` does on stderr. At the
    default damping, which Python resolves as the CLI does, and on the default scenario the
    filter never recovers and gives no warning."""
    gps = pathlib.Path(__file__).resolve().parents[2] / "fixtures" / "scenarios" / "gps-linear.toml"
    pinned = tmp_path / "gps-undamped.toml"
    pinned.write_text(gps.read_text() + "\n[filter_model]\nstructural_damping = 1e-4\n")
    with pytest.warns(UserWarning, match=r"diverged and recovered 2 times in 1000 steps"):
        run = reach.simulate(pinned)
    assert run.summary["recoveries"] == 2
    assert [e["cause"] for e in run.summary["recovery_events"]] == ["runaway", "non-finite"]
    assert run.summary["filter_structural_damping_s"] == pytest.approx(1e-4, rel=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        damped = reach.simulate(gps)
        assert damped.summary["recoveries"] == 0
        # the CLI's default, which gives the model's second wet mode a 3 % damping ratio
        assert damped.summary["filter_structural_damping_s"] > 10 * 1e-4
        assert reach.simulate(short_default()).summary["recoveries"] == 0


def test_the_adaptive_health_noise_is_the_clis():
    """`[health_noise]` reaches the same estimator from Python: on the default's 10 s (seed 43,
    which no setting was chosen on) the adaptive walk ends closer to the truth, as on every
    held-out seed measured (RMS 0.49-0.76 of the fixed walk's), and a bad value is refused
    with its field named."""
    fixed = short_default(10.0)
    fixed["run"]["seed"] = 43
    adaptive = {**fixed, "health_noise": {"adaptive": True}}
    a = reach.simulate(adaptive).summary
    f = reach.simulate(fixed).summary
    assert a["rms"] < 0.85 * f["rms"], (a["rms"], f["rms"])
    assert a["rating"] == "excellent"
    bad = {**fixed, "health_noise": {"adaptive": True, "memory": 1.5}}
    with pytest.raises(reach.InputError, match=r"health_noise\.memory"):
        reach.simulate(bad)


def test_bad_scenario_dict_names_the_field():
    d = short_default()
    d["run"]["dt"] = -0.01
    with pytest.raises(reach.InputError) as e:
        reach.simulate(d)
    msg = str(e.value)
    assert "<dict>" in msg and "run.dt" in msg, msg
    assert isinstance(e.value, ValueError)


def test_bad_scenario_file_gives_the_cli_message(tmp_path, reach_bin):
    bad = tmp_path / "bad.toml"
    bad.write_text('[run]\nduration = 2.0\n\n[gait]\npreset = "sideways"\n')
    with pytest.raises(reach.InputError) as e:
        reach.simulate(bad)
    msg = str(e.value)
    assert str(bad) in msg and "gait" in msg, msg
    p = subprocess.run(
        [reach_bin, "simulate", "--config", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert msg in p.stderr, (msg, p.stderr)
    # A syntax error names the line, as the CLI's does.
    bad.write_text("[run]\nduration = = 2\n")
    with pytest.raises(reach.InputError, match="line 2"):
        reach.simulate(str(bad))
    with pytest.raises(reach.InputError, match="<string>"):
        reach.simulate("[run]\nnot_a_key = 1\n")
    with pytest.raises(reach.InputError, match="None"):
        reach.simulate({"run": {"duration": None}})


def test_replay_bad_log_names_the_file(tmp_path):
    log = tmp_path / "short.csv"
    log.write_text("t,bend_1,bend_2,bend_3\n0,0,0\n")
    with pytest.raises(reach.InputError, match="short.csv"):
        reach.replay(log)


def test_fish_mirror_torques_mirror_the_body():
    a, b = reach.Fish("paper-sim-5"), reach.Fish("paper-sim-5", dt=0.01)
    assert a.n_actuators == 5 and a.node_positions().shape == (a.n_nodes, 2)
    # At rest with no torque the body stays straight on the x axis.
    a.step(np.zeros(5))
    assert np.max(np.abs(a.node_positions()[:, 1])) < 1e-12
    a.reset()
    u = np.array([0.5, 0.0, 0.0, 0.0, -0.2])
    for _ in range(20):
        a.step(u)
        b.step(-u)
    assert a.t == pytest.approx(0.2)
    ba, bb = a.bends(), b.bends()
    # The torque bends A1; the mirrored torques give the mirror image (y and bends negated).
    assert abs(ba[0]) > 1e-3, ba
    np.testing.assert_allclose(ba, -bb, rtol=0, atol=1e-12)
    pa, pb = a.node_positions(), b.node_positions()
    np.testing.assert_allclose(pa[:, 0], pb[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pa[:, 1], -pb[:, 1], rtol=0, atol=1e-12)
    with pytest.raises(reach.InputError, match="4 values"):
        a.step([0.0] * 4)
    with pytest.raises(reach.InputError):
        reach.Fish("no-such-fish")


def test_every_public_function_has_a_docstring():
    for name in reach.__all__:
        obj = getattr(reach, name)
        if name == "__version__":
            continue
        assert obj.__doc__ and len(obj.__doc__.strip()) > 20, name
    for cls in (reach.Estimator, reach.Fish, reach.Run):
        for attr in dir(cls):
            if not attr.startswith("_"):
                assert getattr(cls, attr).__doc__, f"{cls.__name__}.{attr}"


def test_an_imu_on_a_coarse_filter_model_warns_like_the_cli(tmp_path, reach_bin):
    """`reach simulate`, `replay`, `stream` and `tune` warn of an IMU whose filter-model
    segment has one element (it cannot predict the acceleration it reads); so do
    `reach.simulate` (not `truth_only`) and `reach.replay` (`reach.Estimator` takes bend sensors
    only). The default resolution, or the truth alone, says nothing."""
    # No health event: the default one at 1 s lies past this run's end, and is warned about.
    base = (
        "health = []\n[run]\nduration = 0.05\n"
        '[[sensors]]\nkind = "imu"\nactuators = [1, 3]\n'
    )
    coarse = base + "[filter_model]\nelements_per_segment = 1\n"
    match = r"IMU on A1, A3 sits on a filter-model segment of fewer than 2 elements"
    with pytest.warns(UserWarning, match=match):
        run = reach.simulate(coarse)
    cfg = tmp_path / "coarse.toml"
    cfg.write_text(coarse)
    out = tmp_path / "run"
    subprocess.run(
        [reach_bin, "simulate", "--config", cfg, "--truth-only", "--quiet", "--out", out],
        check=True,
    )
    with pytest.warns(UserWarning, match=match):
        reach.replay(out / "measurements.csv", scenario=coarse)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reach.simulate(coarse, truth_only=True)
        reach.simulate(base)
        reach.replay(out / "measurements.csv", scenario=base)
    assert run.summary["rating"]


def test_observability_gives_the_commands_bounds(tmp_path, reach_bin):
    """`reach.observability` runs `reach observability`'s analysis: the same placements in the
    same order, the same bound per actuator (to the 4 decimals the CSV keeps) and the same most
    confused pair; a list of actuator lists is the same request as the flag's string."""
    out = tmp_path / "obs"
    subprocess.run(
        [reach_bin, "observability", "--sensor", "bend", "--placements", "S14,S245,S2",
         "--duration", "3", "--out", str(out)],
        check=True, capture_output=True,
    )
    with open(out / "observability.csv", newline="") as f:
        cli = list(csv.DictReader(f))
    rows = reach.observability(sensor="bend", placements="S14,S245,S2", duration=3)
    assert [r["placement"] for r in rows] == [c["placement"] for c in cli]
    for r, c in zip(rows, cli):
        assert r["sensor"] == c["type"] == "bend"
        assert r["sd"].shape == (5,) and r["correlation"].shape == (5, 5)
        for a in range(5):
            want = float(c[f"sd_a{a + 1}"])
            assert abs(r["sd"][a] - want) <= 5e-5 + 1e-12 * want, (r["placement"], a)
        assert f"{r['worst_sd']:.4f}" == c["worst_sd"]
        a, b, corr = r["most_confused"]
        assert (str(a), str(b), f"{corr:.4f}") == (c["confused_a"], c["confused_b"], c["correlation"])
        # A bend sensor resolves its own actuator: each placed actuator's bound is below that of
        # every actuator without a sensor.
        placed = [r["sd"][k - 1] for k in r["actuators"]]
        unplaced = [r["sd"][k] for k in range(5) if k + 1 not in r["actuators"]]
        assert max(placed) < min(unplaced), r
    listed = reach.observability(sensor="bend", placements=[[1, 4], [2, 4, 5], [2]], duration=3)
    assert [(r["placement"], list(r["sd"])) for r in listed] == [
        (r["placement"], list(r["sd"])) for r in rows
    ]


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"sensor": "gps"}, reach.InputError, r"sensor: \"gps\" is not \"imu\" or \"bend\""),
        ({"sensor": 1}, reach.InputTypeError, r"sensor: expected"),
        ({"placements": "S16"}, reach.InputError, r"placements: \"S16\" names A6"),
        ({"placements": [[1, 1]]}, reach.InputError, r"placements: \"S11\" lists A1 twice"),
        ({"placements": [[1, 4], [4, 1]]}, reach.InputError, r"placements: S14 is given twice"),
        ({"placements": [[0]]}, reach.InputError, r"placements\[0\]\[0\]: 0 is no actuator"),
        ({"placements": [[1.5]]}, reach.InputTypeError, r"placements\[0\]\[0\]: expected an integer"),
        ({"placements": [[True]]}, reach.InputTypeError, r"placements\[0\]\[0\]: expected an integer"),
        ({"placements": ["S14"]}, reach.InputTypeError, r"placements\[0\]: expected a list"),
        ({"placements": []}, reach.InputError, r"placements: an empty list"),
        ({"placements": 14}, reach.InputTypeError, r"placements: expected"),
        ({"health": [1, 1, 1]}, reach.InputError, r"health: 3 values for a fish of 5 actuators"),
        ({"health": ["1"] * 5}, reach.InputError, r"health"),
        ({"skip_s": 5.0}, reach.InputError, r"skip_s"),
        ({"delta": "0.1"}, reach.InputTypeError, r"delta: expected a real number"),
        ({"duration": -1.0}, reach.InputError, r"duration"),
    ],
)
def test_observability_refuses_bad_arguments_naming_them(kwargs, error, match):
    args = {"sensor": "bend", "placements": "S1", "duration": 3, **kwargs}
    with pytest.raises(error, match=match):
        reach.observability(**args)
