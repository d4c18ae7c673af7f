"""Shared fixtures: the repository's paths and the built `reach` binary."""

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
TRIALS = ROOT / "fixtures" / "trials"


@pytest.fixture(scope="session")
def reach_bin():
    """The `reach` command (REACH_BIN, else target/debug/reach as `cargo test` builds it)."""
    path = pathlib.Path(os.environ.get("REACH_BIN", ROOT / "target" / "debug" / "reach"))
    if not path.exists():
        pytest.fail(f"{path}: no reach binary; run `cargo build -p reach-cli` or set REACH_BIN")
    return str(path)


@pytest.fixture(scope="session")
def trials():
    """fixtures/trials (synthetic ucsd-3 logs, their calibration and stiffness)."""
    return TRIALS
