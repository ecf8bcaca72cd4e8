"""A plain NumPy reference of SoaringEnv.step, one glider at a time.

The same equations as glider_jax (6-DOF rigid body with Ixz, linear aerodynamics
with the rotary-gust roll rate, PI-feedforward attitude controller with
anti-windup, the Gaussian updraft, classical RK4, the paper's reward, break
conditions and auto-reset), written the straightforward way: (3,) float64 arrays,
``@`` and ``np.cross``, looped in Python per glider. It is the peer that
benchmarks/env_throughput.py measures the vectorised JAX step against, and it
checks that both agree.

Only the parameter values are read from glider_jax (Airframe, GaussianUpdraft and
EnvParams defaults); nothing of its code runs here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CUE_SCALE = np.array([1, 1, 1, 1, 1, 1, 1, 1, 1, 100.0, 1, 100.0])


def _shifted(y, k, h):
    """y + h k for lists of arrays."""
    return [yi + h * ki for yi, ki in zip(y, k, strict=True)]


@dataclass
class NumpyGlider:
    """Parameters as plain floats, taken from the glider_jax defaults."""

    af: dict
    field: dict
    env: dict

    @classmethod
    def from_glider_jax(cls, params=None) -> NumpyGlider:
        import dataclasses

        from glider_jax import EnvParams

        params = EnvParams() if params is None else params
        af = {f.name: float(getattr(params.airframe, f.name))
              for f in dataclasses.fields(params.airframe)}
        up = {f.name: float(getattr(params.updraft, f.name))
              for f in dataclasses.fields(params.updraft)}
        names = ("start_x start_y start_altitude start_airspeed start_heading "
                 "pitch_limit roll_limit min_altitude min_airspeed max_airspeed "
                 "max_alpha agent_step_s physics_step_s").split()
        env = {n: float(getattr(params, n)) for n in names}
        env["episode_steps"] = int(params.episode_steps)
        env["substeps"] = int(params.substeps)
        env["cue_mask"] = np.asarray(params.cue_mask, float)
        env["cue_fixed"] = np.asarray(params.cue_fixed, float)
        return cls(af=af, field=up, env=env)

    # -- frames and air --------------------------------------------------------
    @staticmethod
    def dcm(euler):
        phi, theta, psi = euler
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        return np.array([
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ])

    def updraft(self, pos):
        u = self.field
        dx, dy = pos[0] - u["x_c"], pos[1] - u["y_c"]
        return u["w0"] * math.exp(-(dx * dx + dy * dy) / u["spread"])

    def wind_ned(self, pos):
        return np.array([0.0, 0.0, -self.updraft(pos)])

    @staticmethod
    def air_data(v):
        u, vv, w = v
        return (math.sqrt(u * u + vv * vv + w * w), math.atan2(w, u),
                math.atan2(vv, math.sqrt(u * u + w * w)))

    # -- forces and the derivative ---------------------------------------------
    def aero(self, vel_air, rates, gust_p, surfaces):
        a = self.af
        airspeed, alpha, beta = self.air_data(vel_air)
        v_safe = max(airspeed, 1.0)
        p_hat = (rates[0] - gust_p) * a["span"] / (2 * v_safe)
        q_hat = rates[1] * a["chord"] / (2 * v_safe)
        r_hat = rates[2] * a["span"] / (2 * v_safe)
        de, da, dr = surfaces
        cl = a["cl0"] + a["cl_alpha"] * alpha + a["cl_q"] * q_hat + a["cl_de"] * de
        k = 1.0 / (math.pi * a["oswald"] * a["aspect_ratio"])
        cd = a["cd0"] + k * cl * cl
        ca, sa = math.cos(alpha), math.sin(alpha)
        cx = -cd * ca + cl * sa
        cz = -cd * sa - cl * ca
        cy = (a["cy_beta"] * beta + a["cy_p"] * p_hat + a["cy_r"] * r_hat
              + a["cy_da"] * da + a["cy_dr"] * dr)
        c_roll = (a["cl_beta"] * beta + a["cl_p"] * p_hat + a["cl_r"] * r_hat
                  + a["cl_da"] * da + a["cl_dr"] * dr)
        c_pitch = a["cm0"] + a["cm_alpha"] * alpha + a["cm_q"] * q_hat + a["cm_de"] * de
        c_yaw = (a["cn_beta"] * beta + a["cn_p"] * p_hat + a["cn_r"] * r_hat
                 + a["cn_da"] * da + a["cn_dr"] * dr)
        qbar_s = 0.5 * a["air_density"] * airspeed ** 2 * a["wing_area"]
        force = qbar_s * np.array([cx, cy, cz])
        moment = qbar_s * np.array([c_roll, c_pitch, c_yaw]) * np.array(
            [a["span"], a["chord"], a["span"]])
        return force, moment

    def __post_init__(self):
        a = self.af
        self.inertia = np.array([[a["ixx"], 0, -a["ixz"]], [0, a["iyy"], 0],
                                 [-a["ixz"], 0, a["izz"]]])
        self.inertia_inv = np.linalg.inv(self.inertia)

    def controller(self, euler, rates, airspeed, setpoints, integral):
        a = self.af
        e_theta = setpoints[0] - euler[1]
        e_phi = setpoints[1] - euler[0]
        u_theta = (a["pitch_kp"] * e_theta + a["pitch_ki"] * integral[0]
                   - a["pitch_kf"] * rates[1])
        u_phi = (a["roll_kp"] * e_phi + a["roll_ki"] * integral[1]
                 - a["roll_kf"] * rates[0])
        # Feed-forward: elevator for Cm = 0 at the lift of a level turn.
        v = max(airspeed, 1.0)
        cos_phi = max(math.cos(euler[0]), 0.5)
        cl_req = a["mass"] * a["gravity"] / (0.5 * a["air_density"] * v * v
                                             * a["wing_area"] * cos_phi)
        det = a["cl_alpha"] * a["cm_de"] - a["cl_de"] * a["cm_alpha"]
        de_trim = (a["cl_alpha"] * -a["cm0"]
                   - a["cm_alpha"] * (cl_req - a["cl0"])) / det
        de = min(max(de_trim - u_theta, -a["de_limit"]), a["de_limit"])
        da = min(max(u_phi, -a["da_limit"]), a["da_limit"])
        return np.array([de, da, 0.0]), np.array([e_theta, e_phi])

    def derivative(self, y, setpoints):
        """d/dt of y = (pos, vel_body, euler, rates, integral), each a numpy array."""
        a = self.af
        pos, vel, euler, rates, integral = y
        c_nb = self.dcm(euler)
        vel_air = vel - c_nb.T @ self.wind_ned(pos)
        airspeed = self.air_data(vel_air)[0]
        surfaces, errors = self.controller(euler, rates, airspeed, setpoints, integral)
        half = 0.5 * a["span"] * c_nb[:, 1]
        tau = self.updraft(pos - half) - self.updraft(pos + half)
        force, moment = self.aero(vel_air, rates, tau / a["span"], surfaces)
        phi, theta = euler[0], euler[1]
        gravity = a["gravity"] * np.array([-math.sin(theta),
                                           math.sin(phi) * math.cos(theta),
                                           math.cos(phi) * math.cos(theta)])
        vel_dot = force / a["mass"] + gravity - np.cross(rates, vel)
        rates_dot = self.inertia_inv @ (moment - np.cross(rates, self.inertia @ rates))
        p, q, r = rates
        sf, cf, tt = math.sin(phi), math.cos(phi), math.tan(theta)
        euler_dot = np.array([p + (q * sf + r * cf) * tt, q * cf - r * sf,
                              (q * sf + r * cf) / math.cos(theta)])
        return (c_nb @ vel, vel_dot, euler_dot, rates_dot, errors)

    def hold_setpoints(self, y, setpoints):
        a, env = self.af, self.env
        dt = env["agent_step_s"] / env["substeps"]
        limit = np.array([a["de_limit"] / a["pitch_ki"], a["da_limit"] / a["roll_ki"]])
        for _ in range(env["substeps"]):
            k1 = self.derivative(y, setpoints)
            k2 = self.derivative(_shifted(y, k1, 0.5 * dt), setpoints)
            k3 = self.derivative(_shifted(y, k2, 0.5 * dt), setpoints)
            k4 = self.derivative(_shifted(y, k3, dt), setpoints)
            y = [yi + dt / 6.0 * (a1 + 2.0 * (b + c) + d)
                 for yi, a1, b, c, d in zip(y, k1, k2, k3, k4, strict=True)]
            y[4] = np.clip(y[4], -limit, limit)
        return y

    # -- the environment --------------------------------------------------------
    def reset(self):
        e = self.env
        pos = np.array([e["start_x"], e["start_y"], -e["start_altitude"]])
        euler = np.array([0.0, 0.0, e["start_heading"]])
        vel = (np.array([e["start_airspeed"], 0.0, 0.0])
               + self.dcm(euler).T @ self.wind_ned(pos))
        state = {"y": [pos, vel, euler, np.zeros(3), np.zeros(2)], "step": 0}
        return self.observe(self.cues(state["y"])), state

    def cues(self, y):
        pos, vel, euler, rates, _ = y
        u = self.field
        c_nb = self.dcm(euler)
        vel_ned = c_nb @ vel
        airspeed, alpha, beta = self.air_data(vel - c_nb.T @ self.wind_ned(pos))
        v_w = self.updraft(pos)
        grad = v_w * np.array([-2 * (pos[0] - u["x_c"]) / u["spread"],
                               -2 * (pos[1] - u["y_c"]) / u["spread"], 0.0])
        half = 0.5 * self.af["span"] * c_nb[:, 1]
        tau = self.updraft(pos - half) - self.updraft(pos + half)
        return np.array([rates[0], rates[1], rates[2], -vel_ned[2], airspeed, alpha,
                         beta, euler[1], euler[0], grad @ vel_ned, v_w, tau])

    def observe(self, cues):
        mask = self.env["cue_mask"]
        return mask * cues * CUE_SCALE + (1 - mask) * self.env["cue_fixed"]

    def step(self, state, action):
        """(obs, state, reward, terminated, truncated), resetting at episode end."""
        e, g = self.env, self.af["gravity"]
        action = np.clip(np.asarray(action, float), -1.0, 1.0)
        setpoints = action * np.array([e["pitch_limit"], e["roll_limit"]])
        cues0 = self.cues(state["y"])
        y = self.hold_setpoints(state["y"], setpoints)
        cues = self.cues(y)
        reward = (g * -y[0][2] + 0.5 * cues[4] ** 2) - (g * -state["y"][0][2]
                                                         + 0.5 * cues0[4] ** 2)
        step = state["step"] + 1
        terminated = bool(-y[0][2] < e["min_altitude"] or cues[4] < e["min_airspeed"]
                          or cues[4] > e["max_airspeed"] or cues[5] > e["max_alpha"]
                          or not np.all(np.isfinite(cues)) or not np.isfinite(reward))
        truncated = bool(step >= e["episode_steps"] and not terminated)
        if not np.isfinite(reward):
            reward = 0.0
        if terminated or truncated:
            obs, new_state = self.reset()
        else:
            obs, new_state = self.observe(cues), {"y": y, "step": step}
        return obs, new_state, float(reward), terminated, truncated
