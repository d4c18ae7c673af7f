"""The examples in python/examples run headless against the built package."""

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def test_health_example_writes_its_figure_headless(tmp_path):
    """health.py with the Agg backend (no display) writes a PNG, and its live estimator (one
    `Estimator.push` per measurement row) ends where `reach.simulate`'s estimate ends."""
    pytest.importorskip(
        "matplotlib", reason="matplotlib is not installed: health.py would print a table, not plot"
    )
    out = tmp_path / "health.png"
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / "health.py"), "--duration", "2", "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", r.stdout
    assert out.stat().st_size > 10_000, "an 8 x 4.5 in figure at 120 dpi with five curves"
    assert f"-> {out}" in r.stdout
    m = re.search(r"live estimator at t = 2\.00 s: \[([^\]]*)\] \(simulate: \[([^\]]*)\]\)", r.stdout)
    assert m, r.stdout
    live, batch = (np.array(g.split(), dtype=float) for g in m.groups())
    assert live.shape == (5,)
    np.testing.assert_array_equal(live, batch)
