#!/usr/bin/env python3
"""The paper's passive observer with the crane term, in numpy, taking the observer role of a
run (Ye et al., eqs. 33-42; the Rust reference is shared/model/src/observer.rs):

    dp run sea_state_2 --out out/py --exec observer='python3 clients/python/examples/observer.py'

Its set-up (model M, D, the applied gains, set-point, crane, initial bias) comes from the run
($DP_STAGE_SETUP, written by `dp run`), so it observes the same vessel as the Rust observer.
Forward Euler at the control step, as the Rust observer; numpy evaluates the sums in another
order, so its estimate agrees with the Rust one to rounding, not bit for bit, and is
deterministic run to run.
"""

import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from dp_client import payloads as p  # noqa: E402
from dp_client.stage import Stage  # noqa: E402

TAU = 2.0 * math.pi


def ssa(a):
    """Wraps an angle to [-pi, pi) (math::ssa)."""
    x = a + math.pi
    if 0.0 <= x < TAU:
        return x - math.pi
    return math.fmod(math.fmod(x, TAU) + TAU, TAU) - math.pi


def rot_z(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_yx(phi, theta):
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array([[ct, st * sf, cf * st], [0.0, cf, -sf], [-st, ct * sf, ct * cf]])


class PassiveObserver:
    """Eqs. 35-42: wave filter xi, low-frequency pose eta, bias b, velocity nu."""

    def __init__(self, spec):
        a = lambda k: np.array(spec[k], dtype=float)  # noqa: E731
        self.m_inv = np.linalg.inv(a("m"))
        self.d = a("d")
        w, lam = a("omega_o"), a("lambda")
        self.aw_stiffness = -w * w
        self.aw_damping = -2.0 * lam * w
        self.k1, self.k2, self.k3, self.k4, self.k5, self.q = (a(k) for k in ("k1", "k2", "k3", "k4", "k5", "q"))
        self.tb_inv = 1.0 / a("t_b")
        self.k5_form = spec["k5_form"]
        self.tip_correction = spec["tip_correction"]
        self.attitude_tc = float(spec["attitude_lowpass_s"])
        self.eta_ref = a("eta_ref")
        crane = spec.get("crane")
        self.tip = None if crane is None else np.array(crane["tip"], dtype=float)
        self.l0 = None if crane is None else float(crane["l0"])
        self.wind = spec.get("wind")
        self.max_innovation = a("max_innovation")
        self.max_speed = a("max_speed")
        self.xi = np.zeros(6)
        self.eta = np.zeros(3)
        self.bias = a("bias")
        self.nu = np.zeros(3)
        self.attitude = np.zeros(2)
        self.started = False

    def tip_shift(self, phi, theta):
        """c of eq. 41: the tip's shift by roll and pitch (body axes)."""
        r = self.tip
        if self.tip_correction == "none":
            return np.zeros(3)
        if self.tip_correction == "rotation":
            d = rot_yx(phi, theta) @ r - r
            return np.array([d[0], d[1], d[1] / r[0] if abs(r[0]) > 1.0 else 0.0])
        x, z = abs(r[0]), abs(r[2])
        lateral = z * math.sin(phi)
        return np.array([math.hypot(x, z) * math.cos(math.atan(z / x) - theta) - x, lateral, -math.asin(lateral / x)])

    def wind_load(self, speed, wind_from, heading):
        """tau_wind of eq. 24 (surge, sway, yaw) from the wind sensor: Blendermann's eq. 5 at the
        wind relative to the estimated velocity (wind.rs, WindLoadModel::load_relative)."""
        w = self.wind
        if w is None:
            return np.zeros(3)
        # The wind blows towards from + pi; its NED velocity, then body axes less the estimate.
        vn, ve = -speed * math.cos(wind_from), -speed * math.sin(wind_from)
        c, s = math.cos(heading), math.sin(heading)
        u_rw = self.nu[0] - (c * vn + s * ve)
        v_rw = self.nu[1] - (-s * vn + c * ve)
        v = math.hypot(u_rw, v_rw)
        if v == 0.0:
            return np.zeros(3)
        gamma = -math.atan2(v_rw, u_rw)
        g = abs(gamma)
        sin_abs, cos = abs(v_rw) / v, u_rw / v
        cdl_af = w["cd_l_af_bow"] if g <= math.pi / 2 else w["cd_l_af_stern"]
        cdl = cdl_af * w["frontal_area_m2"] / w["lateral_area_m2"]
        s2 = 2.0 * sin_abs * cos
        den = 1.0 - 0.5 * w["delta"] * (1.0 - cdl / w["cd_t"]) * s2 * s2
        cx = -cdl_af * cos / den
        cy = w["cd_t"] * sin_abs / den
        cn = (w["centroid_x_m"] / w["length_overall_m"] - 0.18 * (g - math.pi / 2)) * cy
        sign = -1.0 if gamma < 0.0 else 1.0
        q = 0.5 * w["rho_air"] * v * v
        return np.array(
            [
                q * cx * w["frontal_area_m2"],
                q * sign * cy * w["lateral_area_m2"],
                q * sign * cn * w["lateral_area_m2"] * w["length_overall_m"],
            ]
        )

    def crane_term(self, rt, tension, innovation):
        if self.tip is None:
            return np.zeros(3), np.zeros(3), 0.0
        k0 = tension / self.l0
        rc = math.hypot(self.tip[0], self.tip[1])
        kp = np.array([[k0, 0.0, 0.0], [0.0, k0, -rc * k0], [0.0, -rc * k0, rc * rc * k0]])
        corr = np.diag(self.k5 @ innovation)
        k_hat = kp + corr if self.k5_form == "additive" else kp @ (np.eye(3) + corr)
        off = self.eta - self.eta_ref
        off[2] = ssa(off[2])
        at_setpoint = -(k_hat @ (self.q @ self.tip_shift(*self.attitude)))
        return -(k_hat @ (rt @ off)) + at_setpoint, at_setpoint, k0

    def step(self, y, tau, dt):
        """y = [north, east, heading, roll, pitch, tension, wind speed, wind from]; tau = the
        command over the step."""
        y3 = np.array(y[:3])
        if not self.started:
            self.eta = y3.copy()
            self.attitude = np.array(y[3:5])
            self.started = True
        innovation = y3 - (self.eta + self.xi[3:6])
        innovation[2] = ssa(innovation[2])
        r = rot_z(y[2])
        rt = r.T
        if self.attitude_tc > 0.0:
            a = dt / (self.attitude_tc + dt)
            self.attitude = self.attitude + a * (np.array(y[3:5]) - self.attitude)
        else:
            self.attitude = np.array(y[3:5])
        crane, at_setpoint, k0 = self.crane_term(rt, y[5], innovation)
        xi1, xi2 = self.xi[:3], self.xi[3:]
        xi_dot = np.concatenate([xi2, self.aw_stiffness * xi1 + self.aw_damping * xi2]) + self.k1 @ innovation
        eta_dot = r @ self.nu + self.k2 @ innovation
        bias_dot = -self.bias * self.tb_inv + self.k3 @ innovation
        tau_wind = self.wind_load(y[6], y[7], y[2])
        nu_dot = self.m_inv @ (
            -self.d @ self.nu + rt @ self.bias + tau + tau_wind + rt @ (self.k4 @ innovation) + crane
        )
        self.xi = self.xi + xi_dot * dt
        self.eta = self.eta + eta_dot * dt
        self.bias = self.bias + bias_dot * dt
        self.nu = self.nu + nu_dot * dt
        state = np.concatenate([self.xi, self.eta, self.bias, self.nu])
        if not np.all(np.isfinite(state)):
            raise FloatingPointError("non-finite observer state")
        if np.any(np.abs(innovation) > self.max_innovation) or np.any(np.abs(self.nu) > self.max_speed):
            raise FloatingPointError(f"estimate beyond its bounds (innovation {innovation}, speed {self.nu})")
        # The whole state last (ξ̂, filtered attitude), from which a shadow observer restarts.
        return np.concatenate([self.eta, self.nu, self.bias, crane, [k0], innovation, at_setpoint, self.xi, self.attitude])


def main():
    stage = Stage("observer")
    spec = stage.setup.get("observer")
    if spec is None:
        raise SystemExit("this run has no observer to replace (scenario observer.enabled = false)")
    obs = PassiveObserver(spec)
    dt = stage.dt

    def step(k, inputs):
        m = inputs["measurement"].body
        ctl = inputs["command"]
        tau = np.zeros(3) if ctl is None else np.array(ctl.body.command.tau[:])
        y = [m.north, m.east, m.heading, m.roll, m.pitch, m.tension, m.wind_speed, m.wind_from]
        values = [float(v) for v in obs.step(y, tau, dt)]
        est = p.Est()
        est.body.status = p.EstStatus.VALID
        e = est.body.estimate
        # The order obs.step returns them in: η̂, ν̂, b̂, crane load, k0, innovation, crane load
        # at the set-point, ξ̂, low-passed roll and pitch.
        for name, n in [("eta", 3), ("nu", 3), ("bias", 3), ("crane", 3), ("k0", 1), ("innovation", 3),
                        ("crane_at_setpoint", 3), ("xi", 6), ("attitude", 2)]:
            part, values = values[:n], values[n:]
            if n == 1:
                setattr(e, name, part[0])
            else:
                getattr(e, name)[:] = part
        return est

    stage.run(step)


if __name__ == "__main__":
    main()
