#!/usr/bin/env python3
"""Checks the observer FMU with FMPy (run by .ci/run; docs/fmu.md).

1. FMPy's model-description validation finds no problem.
2. fmpy.simulate_fmu driven by a logged run's measurement columns reproduces `dp observe` on the
   same log with the same gains to 1e-12 relative (of each column's largest magnitude).
3. Two instances in one process, with different parameters, stepped in turns, each give what
   they give alone.
4. A communication step other than the observer step is refused with fmi2Error and a logged
   reason, and the instance steps on afterwards.

Usage: check_fmu.py --fmu observer.fmu --log timeseries.csv --observe estimates.csv
Prints one line per check and a closing `N passed, M failed`; exits non-zero on a failure.
"""

import argparse
import ctypes
import shutil
import sys
import traceback

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu

# FMU input <- log column (roll and pitch feed the tip correction, the wind sensor the wind term).
MEAS = [
    ("meas.north", "meas_x"),
    ("meas.east", "meas_y"),
    ("meas.heading", "meas_psi"),
    ("meas.roll", "meas_phi"),
    ("meas.pitch", "meas_theta"),
    ("meas.tension", "meas_tension"),
    ("meas.wind_speed", "meas_wind_speed"),
    ("meas.wind_from", "meas_wind_from"),
]
# The command that acted over the step: the log's previous row (zero before the first), as
# `dp observe` and the closed loop use it.
TAU = [("tau_ctl[1]", "ctl_fx"), ("tau_ctl[2]", "ctl_fy"), ("tau_ctl[3]", "ctl_mz")]
# FMU output -> `dp observe` column.
OUT = [
    ("eta_hat[1]", "est_x"),
    ("eta_hat[2]", "est_y"),
    ("eta_hat[3]", "est_psi"),
    ("nu_hat[1]", "est_u"),
    ("nu_hat[2]", "est_v"),
    ("nu_hat[3]", "est_r"),
    ("b_hat[1]", "est_bias_x"),
    ("b_hat[2]", "est_bias_y"),
    ("b_hat[3]", "est_bias_n"),
    ("crane_load[1]", "est_crane_fx"),
    ("crane_load[2]", "est_crane_fy"),
    ("crane_load[3]", "est_crane_mz"),
    ("k0", "est_k0"),
]
REL_TOL = 1e-12


def read_csv(path):
    return np.genfromtxt(path, delimiter=",", names=True, dtype=float)


def inputs_from_log(log):
    """Per row k: the measurement of row k and the command of row k-1."""
    n = len(log)
    cols = {fmu: log[col] for fmu, col in MEAS}
    for fmu, col in TAU:
        cols[fmu] = np.concatenate(([0.0], log[col][:-1]))
    return cols, n


def rel_errors(got, want):
    """Largest |got - want| per column over the column's largest |want| (0 if the column is 0)."""
    errs = {}
    for fmu, col in OUT:
        scale = np.max(np.abs(want[col]))
        diff = np.max(np.abs(got[fmu] - want[col]))
        errs[fmu] = diff / scale if scale > 0 else diff
    return errs


def check_validation(a):
    problems = validate_fmu(a.fmu)
    assert not problems, "validate_fmu: " + "; ".join(problems)
    md = read_model_description(a.fmu, validate=True)
    co = md.coSimulation
    assert md.fmiVersion == "2.0" and co is not None and co.modelIdentifier == "dp_observer"
    assert not co.canHandleVariableCommunicationStepSize
    units = {v.name: v.unit for v in md.modelVariables if v.type == "Real"}
    missing = [n for n, u in units.items() if not u]
    assert not missing, f"Real variables without a unit: {missing}"
    return f"{len(md.modelVariables)} variables, {len(md.unitDefinitions)} units, GUID {md.guid}"


def check_reproduces_observe(a):
    log = read_csv(a.log)
    want = read_csv(a.observe)
    cols, n = inputs_from_log(log)
    assert len(want) == n, f"dp observe wrote {len(want)} rows for {n} log rows"
    dt = float(read_model_description(a.fmu).defaultExperiment.stepSize)
    t = log["t"]
    assert np.allclose(np.diff(t), dt, rtol=1e-9, atol=0), "the log's rate is not the FMU's step"
    signals = np.zeros(n, dtype=[("time", float)] + [(k, float) for k in cols])
    # The samples on FMPy's own communication points t_0 + k h (the log's times within 1e-9 h
    # of them), so that its linear interpolation returns each sample exactly.
    grid = t[0] + np.arange(n) * dt
    assert np.allclose(t, grid, rtol=0, atol=1e-9 * dt), "the log's times are not on the step grid"
    signals["time"] = grid
    for k, v in cols.items():
        signals[k] = v
    res = simulate_fmu(
        a.fmu,
        start_time=t[0],
        stop_time=t[0] + n * dt,
        output_interval=dt,
        input=signals,
        output=[o for o, _ in OUT],
    )
    # Row 0 is the state before the first step; the step from t_k gives `dp observe`'s row k.
    assert len(res) == n + 1, f"{len(res)} result rows for {n} steps"
    got = res[1:]
    assert np.allclose(got["time"], t + dt, rtol=0, atol=1e-9 * dt)
    errs = rel_errors(got, want)
    worst = max(errs, key=errs.get)
    assert errs[worst] <= REL_TOL, f"{worst}: relative error {errs[worst]:.3e} > {REL_TOL}"
    assert np.max(np.abs(want["est_k0"])) > 0, "the crane term never acted"
    exact = sum(1 for e in errs.values() if e == 0.0)
    return f"{n} steps of {dt} s; worst relative error {errs[worst]:.3e} ({worst}); {exact}/{len(OUT)} columns bit-identical"


class Instance:
    """One FMU2Slave with the log's inputs set exactly, and its logged messages."""

    def __init__(self, md, unzipdir, name, params):
        self.logs = []

        def logger(env, instance, status, category, message):
            self.logs.append((status, category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        libc = ctypes.CDLL(None)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(("calloc", libc))
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(("free", libc))
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=self.callbacks)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            self.fmu.setReal([self.vr[k]], [v])
        self.fmu.exitInitializationMode()
        self.t = 0.0
        self.n = 0
        self.dt = float(md.defaultExperiment.stepSize)
        self.rows = []

    def step(self, cols, k):
        names = list(cols)
        self.fmu.setReal([self.vr[c] for c in names], [float(cols[c][k]) for c in names])
        self.fmu.doStep(currentCommunicationPoint=self.n * self.dt, communicationStepSize=self.dt)
        self.n += 1
        self.rows.append(self.fmu.getReal([self.vr[o] for o, _ in OUT]))

    def result(self):
        arr = np.array(self.rows)
        return {o: arr[:, i] for i, (o, _) in enumerate(OUT)}

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def check_two_instances(a):
    log = read_csv(a.log)
    want = read_csv(a.observe)
    cols, n = inputs_from_log(log)
    md = read_model_description(a.fmu)
    unzipdir = extract(a.fmu)
    try:
        # B: a slower position filter and another set-point, so it must differ from A.
        other = {"gains.K2[1,1]": 0.5, "gains.K2[2,2]": 0.5, "eta_ref[1]": 1.0}
        A = Instance(md, unzipdir, "A", {})
        B = Instance(md, unzipdir, "B", other)
        for k in range(n):
            A.step(cols, k)
            B.step(cols, k)
        alone = Instance(md, unzipdir, "B alone", other)
        for k in range(n):
            alone.step(cols, k)
        ra, rb, rc = A.result(), B.result(), alone.result()
        errs = rel_errors(ra, want)
        worst = max(errs, key=errs.get)
        assert errs[worst] <= REL_TOL, f"A beside B: {worst} relative error {errs[worst]:.3e}"
        for o, _ in OUT:
            assert np.array_equal(rb[o], rc[o]), f"B beside A differs from B alone in {o}"
        d = np.max(np.abs(rb["eta_hat[1]"] - ra["eta_hat[1]"]))
        assert d > 1e-3, f"B's parameters had no effect (north differs by {d:.3e} m)"
        for i in (A, B, alone):
            i.free()
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return f"A beside B matches dp observe (worst {errs[worst]:.3e}); B beside A equals B alone bit for bit; A and B differ by up to {d:.3f} m north"


def check_refuses_other_step(a):
    md = read_model_description(a.fmu)
    unzipdir = extract(a.fmu)
    try:
        i = Instance(md, unzipdir, "refuse", {})
        try:
            i.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=i.dt / 2)
            raise AssertionError("a half step was accepted")
        except FMICallException as e:
            assert e.status == 3, f"status {e.status}, want fmi2Error (3)"
        status, category, message = i.logs[-1]
        assert status == 3 and category == "logStatusError", i.logs[-1]
        assert "communication step size" in message and "fixed observer step" in message, message
        i.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=i.dt)
        i.free()
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return f"logged: {message}"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fmu", required=True)
    p.add_argument("--log", required=True, help="a `dp simulate` timeseries.csv")
    p.add_argument("--observe", required=True, help="`dp observe` on that log with the FMU's gains")
    a = p.parse_args()
    checks = [
        ("model description validates", check_validation),
        ("simulate_fmu reproduces dp observe", check_reproduces_observe),
        ("two instances run independently", check_two_instances),
        ("another step size is refused", check_refuses_other_step),
    ]
    passed = failed = 0
    for name, f in checks:
        try:
            detail = f(a)
            print(f"ok   {name}: {detail}")
            passed += 1
        except Exception as e:  # noqa: BLE001 -- every failure is reported, then counted
            print(f"FAIL {name}: {e}")
            traceback.print_exc()
            failed += 1
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
