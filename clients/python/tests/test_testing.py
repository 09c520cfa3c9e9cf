"""dp_client.testing runs a case through the real `dp check` and returns the run's figures:
they are the run's metrics.json, expectations judge them, and a Python stage given as a role
(the numpy observer of examples/observer.py) runs the loop with the estimate the Rust
observer gives, to rounding."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dp_client.testing import SuiteError, dp_case, run_case  # noqa: F401 (dp_case: a fixture)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "observer.py"


def test_figures_are_the_runs_metrics_and_expectations_judge_them(dp, tmp_path):
    r = run_case("sea_state_2", seeds=[1, 2], duration_s=20, dp=dp, out=tmp_path,
                 expect=["complete == true", "position.y.rmse < 1e-9"])
    assert sorted(r) == [1, 2]
    for seed in (1, 2):
        run = next(x for x in r.runs if x["seed"] == seed)
        on_disk = json.loads((Path(run["dir"]) / "metrics.json").read_text())
        assert r[seed]["position"] == on_disk["position"]
        assert r.figure("steps", seed) == 200  # 20 s at 10 Hz
    # The position estimate is off by centimetres, not by nanometres: that expectation fails,
    # each seed on its own line, with the value it saw.
    assert not r.passed
    failed = [v for v in r.verdicts if not v["pass"]]
    assert [v["seed"] for v in failed] == [1, 2]
    assert all(1e-9 < float(v["value"]) < 1.0 for v in failed)
    assert "FAIL case" in r.output and "position.y.rmse" in r.output
    # Different seeds, different noise: different figures.
    assert r.figure("position.y.rmse", 1) != r.figure("position.y.rmse", 2)


def test_a_bad_expectation_is_refused_by_name(dp, tmp_path):
    with pytest.raises(SuiteError, match=r"case\.toml:\d+:\d+: key `case\[0\]\.expect\[0\]`.*position\.y\.rmsx"):
        run_case("sea_state_2", duration_s=10, dp=dp, out=tmp_path, expect=["position.y.rmsx < 1"])


def _has_stage_packages():
    p = subprocess.run([sys.executable, "-c", "import iceoryx2, numpy"], capture_output=True)
    return p.returncode == 0


def test_a_python_stage_as_the_observer_matches_the_rust_one(dp, dp_case):
    if not _has_stage_packages():
        if os.environ.get("DP_REQUIRE_PYTHON"):
            pytest.fail(f"{sys.executable} lacks iceoryx2 and numpy, and DP_REQUIRE_PYTHON is set")
        pytest.skip(f"{sys.executable} lacks iceoryx2 and numpy")
    rust = dp_case("sea_state_2", duration_s=30, dp=dp)
    py = dp_case("sea_state_2", duration_s=30, dp=dp, exec={"observer": [sys.executable, str(EXAMPLE)]},
                 expect=["complete == true"])
    assert py.passed, py.output
    assert py.runs[0]["runner"] == "dp run" and rust.runs[0]["runner"] == "in-process"
    for path in ["position.x.rmse", "position.y.rmse", "position.psi.rmse", "crane.fx.rmse"]:
        a, b = rust.figure(path), py.figure(path)
        assert math.isfinite(b)
        # numpy sums in another order: the same estimate to rounding (relative 1e-6).
        assert abs(a - b) <= 1e-6 * max(abs(a), 1e-9), (path, a, b)
