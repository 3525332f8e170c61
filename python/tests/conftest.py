"""Shared fixtures: the `pearl` binary the trajectories and run directories are compared with."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def pearl_bin() -> str:
    """The `pearl` CLI: $PEARL_BIN, else target/release/pearl of this checkout (scripts/test.sh
    builds it before the Python tests). Missing, the tests that compare with it fail."""
    path = os.environ.get("PEARL_BIN") or str(
        pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "release" / "pearl"
    )
    if not os.path.isfile(path):
        pytest.fail(
            f"the pearl binary is not at {path}: build it with `cargo build --release -p pearl-host` "
            "or set PEARL_BIN"
        )
    return path


def run_pearl(pearl_bin: str, *args: str) -> str:
    """Runs `pearl ARGS` and returns its standard output (failing the test on an error)."""
    p = subprocess.run([pearl_bin, *args], capture_output=True, text=True)
    assert p.returncode == 0, f"pearl {' '.join(args)} failed: {p.stderr}"
    return p.stdout
