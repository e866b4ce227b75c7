"""Shared fixtures: the repository's circuits and the `cvc` command line the package is
compared against (`CVC_BIN`, else `target/release/cvc` of this checkout)."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CIRCUITS = ROOT / "circuits"


def cli_path():
    p = os.environ.get("CVC_BIN") or str(ROOT / "target" / "release" / "cvc")
    return p if Path(p).is_file() else None


@pytest.fixture(scope="session")
def cli():
    """Runs the `cvc` binary; skips (with the reason printed by `pytest -rs`) without one."""
    path = cli_path()
    if path is None:
        pytest.skip("no cvc binary: build it with `cargo build --release` or set CVC_BIN")

    def run(*args, json_out=False, cwd=None):
        out = subprocess.run([path, *map(str, args)], check=True, capture_output=True, text=True, cwd=cwd)
        return json.loads(out.stdout) if json_out else out.stdout

    return run


@pytest.fixture(scope="session")
def circuits():
    return CIRCUITS
