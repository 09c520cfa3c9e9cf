"""Checking your DP code from pytest: run a case of the crane-vessel simulator through
``dp check`` (docs/check.md) and assert on its figures.

    from dp_client.testing import run_case

    def test_my_observer_keeps_the_estimate_close():
        r = run_case("sea_state_2", duration_s=60,
                     exec={"observer": [sys.executable, "my_observer.py"]})
        assert r.figure("complete") is True
        assert r.figure("position.y.rmse") < 0.05   # m

``run_case`` writes a one-case suite, runs ``dp check`` on it (lockstep in process, or through
``dp run`` when a role is your own program or the mode is paced) and returns a
:class:`CaseResult`: a dict of seed -> that run's ``metrics.json`` (the figures), with the
verdicts of any ``expect`` strings given. The ``dp_case`` fixture is ``run_case`` with its
outputs under pytest's ``tmp_path``: import it into your test module or ``conftest.py``
(``from dp_client.testing import dp_case``), or name ``dp_client.testing`` in the root
``conftest.py``'s ``pytest_plugins``.

The ``dp`` program: the ``dp`` argument, else ``$DP_EXE``, else ``dp`` on ``PATH``.
"""

import json
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["CaseResult", "DpNotFound", "SuiteError", "dp_case", "find_dp", "run_case"]


class DpNotFound(RuntimeError):
    """No ``dp`` program: pass ``dp=``, set ``$DP_EXE`` or put ``dp`` on ``PATH``."""


class SuiteError(ValueError):
    """``dp check`` refused the case (exit status 2): the message names the key."""


def find_dp(dp=None):
    """The ``dp`` program: ``dp``, else ``$DP_EXE``, else ``dp`` on ``PATH``."""
    exe = dp or os.environ.get("DP_EXE") or shutil.which("dp")
    if not exe:
        raise DpNotFound("no dp program: pass dp=..., set $DP_EXE, or put dp on PATH")
    return str(exe)


class CaseResult(dict):
    """seed -> the run's ``metrics.json`` as a dict; ``verdicts`` (one dict per expectation and
    seed: expectation, path, seed, over, value, bound, pass), ``passed``, ``runs`` (seed, dir,
    runner, seconds, error) and ``output`` (the verdict lines ``dp check`` printed)."""

    def __init__(self, report, output):
        case = report["cases"][0]
        super().__init__({r["seed"]: r["metrics"] for r in case["runs"]})
        self.verdicts = case["verdicts"]
        self.runs = case["runs"]
        self.passed = all(v["pass"] for v in self.verdicts)
        self.output = output

    def figure(self, path, seed=None):
        """The value at a dotted ``metrics.json`` path (``position.y.rmse``,
        ``dp.max_offset_loading[0]``) of the run with ``seed`` (default: the only or first)."""
        seed = next(iter(self)) if seed is None else seed
        value = self[seed]
        if value is None:
            raise KeyError(f"seed {seed} gave no metrics.json: {self._error(seed)}")
        for part in path.replace("[", ".[").split("."):
            if not part:
                continue
            value = value[int(part[1:-1])] if part.startswith("[") else value[part]
        return value

    def values(self, path):
        """``figure(path)`` of every seed, in seed order."""
        return [self.figure(path, s) for s in self]

    def _error(self, seed):
        return next((r["error"] for r in self.runs if r["seed"] == seed), None)


def _toml(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    return json.dumps(str(value))


def _file_or_name(x):
    """A path that exists, made absolute (the suite lives in a temporary folder), else a name."""
    if x is None:
        return None
    p = Path(x)
    return str(p.resolve()) if p.exists() else str(x)


def _suite_text(scenario, seeds, duration_s, gains, vessel, mode, speed, exec, expect):
    keys = {
        "name": "case",
        "scenario": _file_or_name(scenario),
        "seeds": list(seeds) if seeds is not None else None,
        "duration_s": float(duration_s) if duration_s is not None else None,
        "gains": _file_or_name(gains),
        "vessel": _file_or_name(vessel),
        "mode": mode,
        "speed": float(speed) if speed is not None else None,
        "golden": "off",
        "exec": {r: c if isinstance(c, str) else shlex.join([str(a) for a in c]) for r, c in (exec or {}).items()}
        or None,
        "expect": list(expect),
    }
    lines = ["[[case]]"] + [f"{k} = {_toml(v)}" for k, v in keys.items() if v is not None]
    return "\n".join(lines) + "\n"


def run_case(scenario="sea_state_2", *, seeds=None, duration_s=None, gains=None, vessel=None,
             mode="lockstep", speed=None, exec=None, expect=(), dp=None, out=None, timeout=None):
    """Runs one case with ``dp check`` and returns its :class:`CaseResult`.

    scenario, gains, vessel: a file or a built-in name (``sea_state_2``, ``paper``).
    seeds: list of seeds (default: the scenario's). duration_s: simulated seconds per run.
    mode: ``lockstep`` or ``paced`` (``speed`` times real time). exec: role -> command (a
    string for ``sh -c``, or a list of arguments), e.g. ``{"observer": [sys.executable,
    "obs.py"]}``: your program takes that role (docs/protocol.md). expect: expectation strings
    (``"position.y.rmse <= 0.02"``); a failing one sets ``passed`` to False, it does not raise.
    out: folder of the runs (default: a temporary one, kept). Raises :class:`SuiteError` when
    ``dp check`` refuses the case and ``RuntimeError`` when it cannot finish.
    """
    exe = find_dp(dp)
    work = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="dp-case-"))
    work.mkdir(parents=True, exist_ok=True)
    suite = work / "case.toml"
    suite.write_text(_suite_text(scenario, seeds, duration_s, gains, vessel, mode, speed, exec, expect))
    report = work / "report.json"
    p = subprocess.run(
        [exe, "check", str(suite), "--out", str(work / "runs"), "--json", str(report)],
        capture_output=True, text=True, timeout=timeout,
    )
    if p.returncode == 2:
        raise SuiteError(p.stderr.strip())
    if p.returncode not in (0, 1):
        raise RuntimeError(f"dp check failed ({p.returncode}): {p.stderr.strip()}")
    return CaseResult(json.loads(report.read_text()), p.stdout)


try:
    import pytest

    @pytest.fixture
    def dp_case(tmp_path):
        """``run_case`` with its suite and runs under ``tmp_path`` (one folder per call)."""
        calls = []

        def run(scenario="sea_state_2", **kw):
            calls.append(None)
            kw.setdefault("out", tmp_path / f"dp-case-{len(calls)}")
            return run_case(scenario, **kw)

        return run

except ImportError:  # pytest is optional: run_case works without it
    dp_case = None
