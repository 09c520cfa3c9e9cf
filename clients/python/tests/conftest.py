"""Finds the `dp` program: $DP_EXE, else `dp` on PATH, else the workspace's target/debug/dp
(built by `cargo test` / `cargo build`), else target/release/dp."""

import os
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "clients" / "python"))


def find_dp():
    exe = os.environ.get("DP_EXE")
    if exe:
        return exe
    for cand in [REPO / "target" / "debug" / "dp", REPO / "target" / "release" / "dp"]:
        if cand.is_file():
            return str(cand)
    on_path = shutil.which("dp")
    if on_path:
        return on_path
    pytest.fail("no dp program: build it (cargo build --bins) or set DP_EXE")


@pytest.fixture(scope="session")
def dp():
    return find_dp()
