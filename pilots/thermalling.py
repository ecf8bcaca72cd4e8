"""A classical thermalling pilot (docs/study.md, B3): ArduPilot's scheme, no learning.

ArduPilot's soaring mode (ArduSoar; Tabor, Guilliard and Kolobov, IROS 2018) in
the same simulator, flying the same actions in [-1, 1]^2 that SoaringEnv maps to
pitch and roll setpoints for the PI-feedforward attitude loop:

1. A netto variometer (libraries/AP_Soaring/Variometer.cpp) built only from what a
   glider measures: the total-energy climb rate V_h + V_a dV_a/dt / g, here the
   mean over the last agent step, dE/dt / g from the altitude (GPS / baro) and the
   airspeed (pitot), plus the polar sink at the airspeed and bank (load factor
   1 / cos(roll), as Variometer::calculate_aircraft_sinkrate does, with the
   airframe's parabolic polar). The reading is placed at the midpoint of the step.
2. Cruise wings level until the reading exceeds the trigger SOAR_VSPEED; then a
   4-state extended Kalman filter on the thermal [strength W (m/s), radius R (m),
   north x_c (m), east y_c (m)] with the measurement model
   z = W exp(-((x - x_c)^2 + (y - y_c)^2) / R^2)
   (libraries/AP_Soaring/ExtendedKalmanFilter.cpp), reset with the centre
   SOAR_DIST_AHEAD ahead of the glider (SoaringController::init_thermalling).
3. Circle the low-passed estimate at the radius V^2 / (g tan(thermal bank))
   (SoaringController::get_thermalling_radius). Default guidance: a fixed bank
   whose circle centre is pulled onto the estimate (centre_pull_bank);
   ArduPilot's L1 loiter (libraries/AP_L1_Control, AP_L1_Control::update_loiter,
   roll = atan(a_lat / g)) is kept as use_l1 = 1. Both act on the state predicted
   lead_s ahead, and the roll setpoint is rate-limited, because the agent step
   holds each setpoint for 1 s and the roll loop lags by about that much.
4. Pitch: the steady-turn attitude at the target airspeed and commanded bank, plus
   an optional PI on the airspeed error (ArduPilot uses TECS for this).

The pilot reads from the EnvState only what a glider measures: position (GPS),
ground velocity, attitude, and the airspeed from the air-relative velocity (a
pitot); from EnvParams only the agent step, the airframe (its polar) and the
action scaling. It never reads the updraft's parameters: the air enters only
through the measured energy rate. Deviations from ArduPilot are marked
"deviation" in the field comments of ThermallingPilot. SI units and radians.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from agents import acting
from glider_jax.aerodynamics import air_data, drag_coefficient
from glider_jax.airframe import DEG, Airframe
from glider_jax.cues import CUE
from glider_jax.dynamics import air_relative_velocity
from glider_jax.env import EnvState, SoaringEnv
from glider_jax.state import body_to_ned_vector
from glider_jax.trim import alpha_elevator_for_lift

#: Largest load factor the sink model assumes (a 60 deg bank), as the controller.
MAX_LOAD_FACTOR = 2.0
#: ArduPlane runs update_soaring (and so the thermal EKF) at 50 Hz
#: (ArduPlane/ArduPlane.cpp scheduler table); SOAR_Q1, SOAR_Q2 are per update.
ARDUPILOT_UPDATE_HZ = 50.0


@struct.dataclass
class ThermallingPilot:
    """Tunable parameters of the pilot; every field is a pytree leaf (vmappable).

    Defaults are ArduPilot's published ones where ArduPilot has the quantity
    (file named beside each), SI units and radians.
    """

    # Thermal EKF, libraries/AP_Soaring/AP_Soaring.cpp and AP_Soaring.h
    q1: float = 0.001  # m/s, SOAR_Q1: process noise std of strength per update
    q2: float = 0.03  # m, SOAR_Q2: process noise std of radius, position per update
    # deviation: SOAR_R = 0.45 m/s is per 50 Hz sample; our one reading is the
    # mean over 1 s (R = 0.45 gives 4.1 kJ/kg less well centred, see the report)
    r_meas: float = 0.2  # m/s, measurement noise std
    dist_ahead: float = 5.0  # m, SOAR_DIST_AHEAD: initial centre ahead of glider
    init_radius: float = 80.0  # m, INITIAL_THERMAL_RADIUS (AP_Soaring.h)
    # deviation: INITIAL_STRENGTH_COVARIANCE is 0.0049 (m/s)^2; the reading that
    # triggers at the thermal's edge is ~1/8 of its strength, so W must move
    init_strength_var: float = 1.0  # (m/s)^2
    init_radius_var: float = 400.0  # m^2, INITIAL_RADIUS_COVARIANCE
    init_position_var: float = 400.0  # m^2, INITIAL_POSITION_COVARIANCE
    min_radius: float = 40.0  # m, ExtendedKalmanFilter::update clamps X[1] >= 40
    # Process noise is per update; ArduPilot updates at 50 Hz, we once per agent
    # step, so Q is scaled by updates_per_s * agent_step_s (deviation: none in AP).
    updates_per_s: float = ARDUPILOT_UPDATE_HZ
    # Mode switching and circling, AP_Soaring.cpp
    vspeed: float = 0.7  # m/s, SOAR_VSPEED: netto that triggers thermalling
    # deviation: SOAR_THML_BANK is 30 deg ("typically 30 - 45 degrees works
    # well"); 35 deg suits this 5.5 kg glider at 10 m/s (4.17 vs 4.34 kJ/kg)
    thermal_bank: float = 35.0 * DEG  # rad
    # L1 loiter, libraries/AP_L1_Control/AP_L1_Control.cpp
    l1_period: float = 17.0  # s, NAVL1_PERIOD
    l1_damping: float = 0.75  # NAVL1_DAMPING
    loiter_direction: float = 1.0  # +1 clockwise seen from above (right turns)
    # ROLL_LIMIT_DEG is 45 deg (ArduPlane); here the centre pull's upper bound
    max_bank: float = 40.0 * DEG  # rad
    capture_margin: float = 1.0  # deviation: see l1_loiter_accel (ArduPilot: 0)
    # Guidance: 0 = fixed-bank circling with a centre pull (default, see
    # centre_pull_bank), 1 = ArduPilot's L1 loiter (l1_loiter_accel).
    use_l1: float = 0.0
    pull_gain: float = 1.5 * DEG  # rad of bank per m of centre error along track
    min_pull_bank: float = 10.0 * DEG  # rad, the least bank the pull may command
    # deviation: guidance on the state predicted lead_s ahead at the current turn
    # rate (a 1 s setpoint hold and the roll loop's lag at the 1 Hz agent step)
    lead_s: float = 1.0  # s
    # deviation: the roll setpoint moves at most this much per second, because the
    # 1 s hold of a setpoint step overshoots the roll loop at steep banks
    max_roll_rate: float = 15.0 * DEG  # rad/s
    # The loiter circles the low-passed estimate, time constant 3 tau / (2 pi), tau
    # the time of one circle (SoaringController::update_thermalling and
    # Variometer::calculate_circling_time_constant, with the thermalling radius).
    # deviation: 1 circle instead of ArduPilot's 3 (4.34 vs 4.15 kJ/kg)
    centre_filter_circles: float = 1.0
    # Speed (deviation: instead of TECS): the pitch of a steady turn at the target
    # airspeed and the commanded bank, plus an optional PI on the airspeed error
    # (off by default: at the 1 Hz step it couples with the roll and stalls)
    thermal_airspeed: float = 10.0  # m/s, SOAR_THML_ARSPD (0 in AP: cruise speed)
    cruise_airspeed: float = 10.0  # m/s, before a thermal is detected
    speed_kp: float = 0.0  # rad per m/s of airspeed above the target
    speed_ki: float = 0.0  # rad per m of integrated airspeed error
    speed_integral_limit: float = 5.0 * DEG  # rad, anti-windup on ki * integral

    def init(self, env_state: EnvState, env_params) -> PilotState:
        """Pilot state before the first step (no variometer reading yet)."""
        return _init(self, env_state, env_params)

    def act(self, pilot_state: PilotState, env_state: EnvState, env_params, key):
        """One agent step: ``(action (2,) in [-1, 1], PilotState)``.

        Reads the variometer over the last step, runs the trigger and the EKF,
        and commands the loiter bank and the airspeed-holding pitch; ``key`` is
        unused (the pilot is deterministic).
        """
        return _act(self, pilot_state, env_state, env_params, key)


@struct.dataclass
class PilotState:
    """The pilot's memory between agent steps (one glider).

    ekf_x (4,): [W m/s, R m, x_c m north, y_c m east]; ekf_p (4, 4) its covariance.
    prev_*: the measurements at the previous agent step (m, m/s, rad) for the
    energy rate; has_prev is False before the first step. netto: last variometer
    reading, m/s; speed_integral: integrated airspeed error, m; centre (2,): the
    low-passed estimate the loiter circles, m; roll_sp: last roll setpoint, rad.
    """

    ekf_x: jax.Array
    ekf_p: jax.Array
    thermalling: jax.Array
    prev_pos: jax.Array
    prev_airspeed: jax.Array
    prev_roll: jax.Array
    has_prev: jax.Array
    netto: jax.Array
    speed_integral: jax.Array
    centre: jax.Array
    roll_sp: jax.Array


# --- measurements -------------------------------------------------------------


def measured_airspeed(env_state: EnvState, env_params) -> jax.Array:
    """Pitot airspeed (m/s): the air-relative velocity the glider flies through.

    Uses the air at the glider only as a pitot does (through the air data), never
    the updraft's parameters.
    """
    flight = env_state.flight
    t = jnp.asarray(env_state.step * env_params.agent_step_s, flight.pos_ned.dtype)
    return air_data(air_relative_velocity(env_params.updraft, flight, t)).airspeed


def ground_velocity(env_state: EnvState) -> jax.Array:
    """GPS velocity (north, east, down), m/s."""
    flight = env_state.flight
    return body_to_ned_vector(flight.euler, flight.vel_body)


def load_factor(roll: jax.Array) -> jax.Array:
    """Load factor 1 / cos(roll) of a level turn, capped at MAX_LOAD_FACTOR."""
    return 1.0 / jnp.maximum(jnp.cos(roll), 1.0 / MAX_LOAD_FACTOR)


def lift_coefficient_turn(af: Airframe, airspeed, roll) -> jax.Array:
    """CL of a level turn: n m g / (q S), n = 1 / cos(roll)."""
    v = jnp.maximum(airspeed, 1.0)
    qbar_s = 0.5 * af.air_density * v * v * af.wing_area
    return load_factor(roll) * af.mass * af.gravity / qbar_s


def polar_sink(af: Airframe, airspeed, roll) -> jax.Array:
    """Still-air sink rate (m/s, positive down) at this airspeed and bank.

    V CD / CL with the parabolic polar CD = CD0 + k CL^2 at the level-turn CL
    (Variometer::calculate_aircraft_sinkrate, with the exact cos(roll)).
    """
    cl = lift_coefficient_turn(af, airspeed, roll)
    return airspeed * drag_coefficient(af, cl) / cl


def netto_reading(af: Airframe, dt, prev_pos, prev_v, prev_roll, pos, v, roll):
    """Netto variometer over one step: (reading m/s, position (2,) m).

    The total-energy climb rate (dh + d(V^2) / 2g) / dt, the step mean of
    V_h + V_a dV_a/dt / g, plus the mean polar sink at the two ends; it is
    attributed to the midpoint of the step's horizontal track.
    """
    dh = prev_pos[2] - pos[2]
    te_rate = (dh + (v * v - prev_v * prev_v) / (2.0 * af.gravity)) / dt
    sink = 0.5 * (polar_sink(af, prev_v, prev_roll) + polar_sink(af, v, roll))
    return te_rate + sink, 0.5 * (prev_pos[:2] + pos[:2])


# --- the thermal EKF ----------------------------------------------------------


def thermal_model(x: jax.Array, pos_xy: jax.Array):
    """Predicted reading W exp(-d^2 / R^2) (m/s) and its Jacobian (4,) wrt x.

    As ExtendedKalmanFilter::measurementpredandjacobian.
    """
    w, r, xc, yc = x[0], x[1], x[2], x[3]
    dx, dy = xc - pos_xy[0], yc - pos_xy[1]
    d2 = dx * dx + dy * dy
    expon = jnp.exp(-d2 / (r * r))
    jac = jnp.stack([expon, 2.0 * w * d2 / r**3 * expon,
                     -2.0 * w * dx / (r * r) * expon,
                     -2.0 * w * dy / (r * r) * expon])
    return w * expon, jac


def ekf_reset(pilot: ThermallingPilot, strength, pos, yaw):
    """Initial (x (4,), P (4, 4)): the centre dist_ahead ahead along the yaw.

    As SoaringController::init_thermalling: strength = the trigger reading.
    """
    x = jnp.stack([strength, pilot.init_radius + 0.0 * strength,
                   pos[0] + pilot.dist_ahead * jnp.cos(yaw),
                   pos[1] + pilot.dist_ahead * jnp.sin(yaw)])
    p = jnp.diag(jnp.stack([pilot.init_strength_var, pilot.init_radius_var,
                            pilot.init_position_var, pilot.init_position_var]
                           ).astype(x.dtype))
    return x, p


def ekf_update(pilot: ThermallingPilot, x, p, z, pos_xy, dt):
    """One predict-update of ExtendedKalmanFilter::update (no wind drift).

    Identity dynamics, P += Q with Q = diag(q1^2, q2^2, q2^2, q2^2) scaled to
    updates_per_s * dt updates; scalar measurement z (m/s) at pos_xy (m); the
    radius kept >= min_radius. Returns (x, P).
    """
    n_updates = pilot.updates_per_s * dt
    q = jnp.stack([pilot.q1**2, pilot.q2**2, pilot.q2**2, pilot.q2**2])
    p = p + jnp.diag(q * n_updates).astype(p.dtype)
    z1, h = thermal_model(x, pos_xy)
    p12 = p @ h
    k = p12 / (h @ p12 + pilot.r_meas**2)
    x = x + k * (z - z1)
    x = x.at[1].set(jnp.maximum(x[1], pilot.min_radius))
    p = p - jnp.outer(k, p12)
    return x, 0.5 * (p + p.T)


# --- guidance -----------------------------------------------------------------


def thermalling_radius(pilot: ThermallingPilot, airspeed, gravity) -> jax.Array:
    """Loiter radius V^2 / (g tan(bank)), m (get_thermalling_radius)."""
    return airspeed * airspeed / (gravity * jnp.tan(pilot.thermal_bank))


def l1_loiter_accel(pilot: ThermallingPilot, pos_xy, vel_xy, centre, radius):
    """Lateral acceleration demand (m/s^2, + to the right) to loiter a circle.

    AP_L1_Control::update_loiter: an L1 capture of the centre outside the circle,
    and on it a PD on the radial error plus the centripetal term, switched where
    the two demands cross; capture only beyond capture_margin * radius outside
    the circle (ArduPilot: 0), else on a small circle the L1 capture, whose L1
    distance is ~V * period / 4, flies a circle of radius ~L1 around the centre.
    """
    speed = jnp.maximum(jnp.linalg.norm(vel_xy), 0.1)
    omega = 2.0 * jnp.pi / pilot.l1_period
    kx, kv = omega * omega, 2.0 * pilot.l1_damping * omega
    l1_dist = pilot.l1_damping * pilot.l1_period * speed / jnp.pi
    k_l1 = 4.0 * pilot.l1_damping**2
    a_air = pos_xy - centre
    dist = jnp.maximum(jnp.linalg.norm(a_air), 1e-3)
    unit = a_air / dist
    xtrack_vel = unit[0] * vel_xy[1] - unit[1] * vel_xy[0]
    ltrack_vel = -(vel_xy @ unit)
    nu = jnp.clip(jnp.arctan2(xtrack_vel, ltrack_vel), -jnp.pi / 2, jnp.pi / 2)
    acc_cap = k_l1 * speed * speed / l1_dist * jnp.sin(nu)
    xtrack_err = dist - radius
    acc_pd = xtrack_err * kx - ltrack_vel * kv
    direction = pilot.loiter_direction
    vel_tangent = xtrack_vel * direction
    acc_pd = jnp.where((ltrack_vel < 0.0) & (vel_tangent < 0.0),
                       jnp.maximum(acc_pd, 0.0), acc_pd)
    acc_ctr = vel_tangent**2 / jnp.maximum(0.5 * radius, radius + xtrack_err)
    acc_circ = direction * (acc_pd + acc_ctr)
    capture = ((xtrack_err > pilot.capture_margin * radius)
               & (direction * acc_cap < direction * acc_circ))
    return jnp.where(capture, acc_cap, acc_circ)


def predict_track(flight, vel_ned, lead_s):
    """Horizontal (position (2,) m, velocity (2,) m/s) lead_s ahead.

    Assumes the present ground speed and turn rate (gyros: yaw rate
    (q sin(roll) + r cos(roll)) / cos(pitch)), i.e. a circular arc.
    """
    phi, theta = flight.euler[0], flight.euler[1]
    q, r = flight.rates[1], flight.rates[2]
    omega = (q * jnp.sin(phi) + r * jnp.cos(phi)) / jnp.cos(theta)
    angle = omega * lead_s
    c, s = jnp.cos(angle), jnp.sin(angle)
    v = vel_ned[:2]
    vel = jnp.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])
    # exact arc displacement: integral of the rotating velocity over lead_s
    safe = jnp.where(jnp.abs(angle) < 1e-6, 1.0, angle)
    a_sin = jnp.where(jnp.abs(angle) < 1e-6, 1.0, s / safe)
    a_cos = jnp.where(jnp.abs(angle) < 1e-6, 0.0, (1.0 - c) / safe)
    disp = lead_s * jnp.stack([a_sin * v[0] - a_cos * v[1],
                               a_cos * v[0] + a_sin * v[1]])
    return flight.pos_ned[:2] + disp, vel


def filter_centre(pilot, ps, x, thermalling, radius, airspeed, dt):
    """Low-passed EKF centre (2,), m; it jumps to the estimate when thermalling starts.

    First-order filter of time constant centre_filter_circles * tau / (2 pi), tau
    = 2 pi radius / V the time of one circle (ArduPilot's _position_x_filter).
    """
    tau = 2.0 * jnp.pi * radius / jnp.maximum(airspeed, 1.0)
    rc = pilot.centre_filter_circles * tau / (2.0 * jnp.pi)
    gain = dt / (dt + rc)
    start = thermalling & ~ps.thermalling
    prev = jnp.where(start, x[2:], ps.centre)
    return prev + gain * (x[2:] - prev)


def centre_pull_bank(pilot, pos_xy, vel_xy, centre, radius) -> jax.Array:
    """Bank (rad) of a fixed-bank circle whose centre is pulled onto the estimate.

    The circle flown at thermal_bank has its centre c = p + radius n, n the unit
    normal towards the turn; e = estimate - c. Straightening while the track
    points along e moves the circle's centre along e (the glider pilot's rule:
    widen towards the stronger lift), so the bank is
    thermal_bank - pull_gain * (e . t), t the unit track, within
    [min_pull_bank, max_bank], signed by loiter_direction.
    """
    d = pilot.loiter_direction
    speed = jnp.maximum(jnp.linalg.norm(vel_xy), 0.1)
    t = vel_xy / speed
    n = d * jnp.stack([-t[1], t[0]])
    err = centre - (pos_xy + radius * n)
    bank = pilot.thermal_bank - pilot.pull_gain * (err @ t)
    return d * jnp.clip(bank, pilot.min_pull_bank, pilot.max_bank)


def bank_command(pilot: ThermallingPilot, accel, gravity) -> jax.Array:
    """Roll setpoint atan(a_lat / g), rad, within +-max_bank."""
    return jnp.clip(jnp.arctan(accel / gravity), -pilot.max_bank, pilot.max_bank)


def turn_pitch(af: Airframe, airspeed, roll) -> jax.Array:
    """Pitch attitude (rad) of a steady turn: gamma + alpha cos(roll).

    gamma = -sink / V in the air mass, alpha for the level-turn CL at Cm = 0.
    """
    v = jnp.maximum(airspeed, 1.0)
    alpha = alpha_elevator_for_lift(af, lift_coefficient_turn(af, v, roll))[0]
    gamma = -polar_sink(af, v, roll) / v
    return gamma + alpha * jnp.cos(roll)


def pitch_command(pilot, af, airspeed, target, roll, integral):
    """Pitch setpoint (rad): steady-turn attitude at the target + PI on V - target."""
    err = airspeed - target
    return (turn_pitch(af, target, roll) + pilot.speed_kp * err
            + pilot.speed_ki * integral)


# --- the policy ---------------------------------------------------------------


def _init(pilot: ThermallingPilot, env_state: EnvState, env_params) -> PilotState:
    flight = env_state.flight
    dtype = flight.pos_ned.dtype
    zero = jnp.zeros((), dtype)
    x, p = ekf_reset(pilot, zero, flight.pos_ned, flight.euler[2])
    return PilotState(
        ekf_x=x.astype(dtype), ekf_p=p.astype(dtype),
        thermalling=jnp.zeros((), bool), prev_pos=flight.pos_ned,
        prev_airspeed=measured_airspeed(env_state, env_params) + zero,
        prev_roll=flight.euler[0] + zero, has_prev=jnp.zeros((), bool),
        netto=zero, speed_integral=zero, centre=x[2:], roll_sp=zero,
    )


def _estimate(pilot, ps: PilotState, env_state, env_params, airspeed):
    """Variometer, trigger and EKF: the updated (x, P, thermalling, netto)."""
    af, dt = env_params.airframe, env_params.agent_step_s
    flight = env_state.flight
    netto, mid = netto_reading(af, dt, ps.prev_pos, ps.prev_airspeed, ps.prev_roll,
                               flight.pos_ned, airspeed, flight.euler[0])
    netto = jnp.where(ps.has_prev, netto, 0.0)
    start = ps.has_prev & ~ps.thermalling & (netto > pilot.vspeed)
    x0, p0 = ekf_reset(pilot, netto, flight.pos_ned, flight.euler[2])
    x = jnp.where(start, x0, ps.ekf_x)
    p = jnp.where(start, p0, ps.ekf_p)
    thermalling = ps.thermalling | start
    x1, p1 = ekf_update(pilot, x, p, netto, mid, dt)
    x = jnp.where(thermalling, x1, x)
    p = jnp.where(thermalling, p1, p)
    return x, p, thermalling, netto


def _act(pilot, ps: PilotState, env_state: EnvState, env_params, key):
    af, dt = env_params.airframe, env_params.agent_step_s
    flight = env_state.flight
    airspeed = measured_airspeed(env_state, env_params)
    x, p, thermalling, netto = _estimate(pilot, ps, env_state, env_params, airspeed)
    vel = ground_velocity(env_state)
    target = jnp.where(thermalling, pilot.thermal_airspeed, pilot.cruise_airspeed)
    radius = thermalling_radius(pilot, target, af.gravity)
    centre = filter_centre(pilot, ps, x, thermalling, radius, target, dt)
    pos_lead, vel_lead = predict_track(flight, vel, pilot.lead_s)
    accel = l1_loiter_accel(pilot, pos_lead, vel_lead, centre, radius)
    bank_l1 = bank_command(pilot, accel, af.gravity)
    bank_pull = centre_pull_bank(pilot, pos_lead, vel_lead, centre, radius)
    bank = jnp.where(pilot.use_l1 > 0.5, bank_l1, bank_pull)
    roll_sp = jnp.where(thermalling, bank, 0.0)
    step = pilot.max_roll_rate * dt
    roll_sp = jnp.clip(roll_sp, ps.roll_sp - step, ps.roll_sp + step)
    limit = pilot.speed_integral_limit / jnp.maximum(pilot.speed_ki, 1e-9)
    integral = jnp.clip(ps.speed_integral + (airspeed - target) * dt, -limit, limit)
    pitch_sp = pitch_command(pilot, af, airspeed, target, roll_sp, integral)
    action = jnp.stack([pitch_sp / env_params.pitch_limit,
                        roll_sp / env_params.roll_limit])
    new_ps = PilotState(
        ekf_x=x, ekf_p=p, thermalling=thermalling, prev_pos=flight.pos_ned,
        prev_airspeed=airspeed, prev_roll=flight.euler[0],
        has_prev=jnp.ones((), bool), netto=netto, speed_integral=integral,
        centre=centre, roll_sp=roll_sp,
    )
    return jnp.clip(action, -1.0, 1.0).astype(flight.pos_ned.dtype), new_ps



# --- flying -------------------------------------------------------------------


def fly_pilot(pilot: ThermallingPilot, env: SoaringEnv, env_params, key):
    """One episode of env_params.episode_steps agent steps (agents.acting.unroll).

    Returns (R, trajectory): R in J/kg, the rewards summed until the episode ends
    (the terminated step included); trajectory a dict of per-step arrays (leading
    axis episode_steps): the state after the step (pos_ned m, airspeed m/s,
    altitude m, euler rad, alpha rad), the action, reward J/kg, netto m/s, ekf_x,
    thermalling and valid (the step belongs to the episode; after it the flight
    stays frozen). Vmappable over env_params and over the pilot's parameters.
    """
    k_reset, k_loop = jax.random.split(key)
    _, env_state = env.reset(k_reset, env_params)
    dtype = env_state.flight.pos_ned.dtype

    def step(pilot_state, obs, state, k):
        action, new = pilot.act(pilot_state, state, env_params, k)
        extras = {"netto": new.netto, "ekf_x": new.ekf_x,
                  "thermalling": new.thermalling}
        return action, new, extras

    flight = acting.start(env, env_params, k_reset, pilot.init(env_state, env_params),
                          return_dtype=dtype)
    flight, rec = acting.unroll(env, env_params, step, flight, k_loop,
                                env_params.episode_steps)
    info = rec["info"]
    traj = {"pos_ned": info["pos_ned"], "airspeed": info["airspeed"],
            "altitude": info["altitude"], "euler": info["euler"],
            "alpha": info["cues_si"][..., CUE.alpha], "action": rec["action"],
            "reward": rec["reward"], **rec["extras"], "valid": rec["valid"],
            "nonfinite": rec["nonfinite"]}
    return flight.ret, traj
