"""The glider_jax airframe as a JSBSim aircraft, flown open loop as a reference.

``write_aircraft`` turns an ``Airframe`` into a JSBSim 1.3 aircraft file (ft, slug,
lbf inside; the conversions are done here, exactly, rather than by JSBSim's unit
tables). The aerodynamics follow docs/airframe.md term by term: body-axis forces
(JSBSim's X, Y, Z axes: x forward, y right, z down) X = qS(-CD cos a + CL sin a),
Y = qS CY, Z = qS(-CD sin a - CL cos a), moments qS b Cl, qS c Cm, qS b Cn about
the CG (aerodynamic reference point = CG), p_hat = p b/2V, q_hat = q c/2V,
r_hat = r b/2V with V = velocities/vt-fps, alpha and beta from JSBSim's air data.

The JSBSim settings that matter, each worth up to centimetres if left default:

- planet: JSBSim has no flat Earth, so the file carries a non-rotating sphere of
  radius ``PLANET_RADIUS_M`` with J2 = 0, gravity-model 0 (central GM/r^2) and GM
  such that g = 9.80665 m/s^2 exactly at ``REFERENCE_HEIGHT_M`` (2e-7 less 10 m
  higher). Positions map to NED as arc length at that height and height above it.
- density: qbar is 0.5 rho V^2 with ``Airframe.air_density``, not JSBSim's
  atmosphere (whose rho would be 1 % low at 100 m and fall 0.1 % per 10 m).
- integration: 1 ms steps, Adams-Bashforth 4 for all four integrators (the default
  rotational ones are first order); inputs applied through a suspended run (else
  they act one step late) and the Adams-Bashforth history restarted with Euler
  steps after each jump in the inputs or the wind (see ``_run``).
- wind: atmosphere/wind-*-fps after run_ic (ic/vw-*-fps are read-only).
"""

from __future__ import annotations

import math
from pathlib import Path

import jsbsim
import numpy as np

FT = 0.3048  # m per ft (exact)
SLUG = 14.59390293720636  # kg per slug (lbf s^2/ft, exact in SI definitions)
LBM = 0.45359237  # kg per pound-mass (exact)
STANDARD_GRAVITY = 9.80665  # m/s^2

#: Radius of the reference planet (m). Curvature terms scale as 1/R (V^2/R is
#: 1e-6 m/s^2 here); JSBSim's ECEF round-off grows with R: at 1e9 m its bias on
#: the radial coordinate alone gave 1 mm of height error over 30 s, at 1e8 m 0.01 mm.
PLANET_RADIUS_M = 1.0e8
#: Height (m) above the planet where JSBSim's gravity is exactly 9.80665 m/s^2
#: and where arc length maps to flat-Earth distance: the trim altitude.
REFERENCE_HEIGHT_M = 100.0
#: JSBSim's step (s) and its integrator (5 = Adams-Bashforth 4) for all four states.
JSBSIM_DT = 0.001
INTEGRATOR_AB4 = 5
INTEGRATOR_EULER = 1
#: Euler steps that refill the Adams-Bashforth history after a jump in the inputs.
RESTART_STEPS = 3
AIRCRAFT_NAME = "glider_jax"

INTEGRATOR_PROPERTIES = (
    "simulation/integrator/rate/rotational",
    "simulation/integrator/rate/translational",
    "simulation/integrator/position/rotational",
    "simulation/integrator/position/translational",
)
SURFACE_PROPERTIES = ("glider/de-rad", "glider/da-rad", "glider/dr-rad")


def _val(x) -> str:
    """A number as an XML <value>, with all 17 significant digits."""
    return f"<value>{float(x)!r}</value>"


def _prop(name: str) -> str:
    return f"<property>{name}</property>"


def _prod(*items: str) -> str:
    return f"<product>{''.join(items)}</product>"


def _sum(*items: str) -> str:
    return f"<sum>{''.join(items)}</sum>"


def _linear(constant, pairs) -> str:
    """constant + sum(coefficient * property) over (coefficient, property) pairs."""
    return _sum(_val(constant), *(_prod(_val(c), _prop(p)) for c, p in pairs))


def _function(name: str, body: str) -> str:
    return f'<function name="{name}">{body}</function>\n'


def _coefficients_xml(af) -> str:
    """Functions evaluated before the axes: rate hats, qbar, CL, CD, CY, ..., Cn."""
    beta, alpha = "aero/beta-rad", "aero/alpha-rad"
    ph, qh, rh = "glider/p-hat", "glider/q-hat", "glider/r-hat"
    de, da, dr = SURFACE_PROPERTIES
    rho = float(af.air_density) * FT**3 / SLUG  # slug/ft^3
    k = 1.0 / (math.pi * float(af.oswald) * float(af.aspect_ratio))
    vt = _prop("velocities/vt-fps")
    # Not aero/bi2vel, aero/ci2vel: FGAerodynamics updates them after running
    # these pre-functions, so they would lag one step (the previous airspeed).
    half_b, half_c = 0.5 * float(af.span) / FT, 0.5 * float(af.chord) / FT
    out = ""
    for hat, axis, half_length in ((ph, "p", half_b), (qh, "q", half_c),
                                   (rh, "r", half_b)):
        rate = _prop(f"velocities/{axis}-aero-rad_sec")
        out += _function(hat, f"<quotient>{_prod(rate, _val(half_length))}{vt}"
                              "</quotient>")
    out += _function("glider/qbar-psf", _prod(_val(0.5 * rho), vt, vt))
    out += _function("glider/CL", _linear(
        af.cl0, [(af.cl_alpha, alpha), (af.cl_q, qh), (af.cl_de, de)]))
    cl = _prop("glider/CL")
    out += _function("glider/CD", _sum(_val(af.cd0), _prod(_val(k), cl, cl)))
    lateral = {
        "CY": (af.cy_beta, af.cy_p, af.cy_r, af.cy_da, af.cy_dr),
        "Cl": (af.cl_beta, af.cl_p, af.cl_r, af.cl_da, af.cl_dr),
        "Cn": (af.cn_beta, af.cn_p, af.cn_r, af.cn_da, af.cn_dr),
    }
    for name, coeffs in lateral.items():
        pairs = zip(coeffs, (beta, ph, rh, da, dr), strict=True)
        out += _function(f"glider/{name}", _linear(0.0, pairs))
    out += _function("glider/Cm", _linear(
        af.cm0, [(af.cm_alpha, alpha), (af.cm_q, qh), (af.cm_de, de)]))
    return out


def _axes_xml(af) -> str:
    """The six body axes: X, Y, Z forces (lbf) and roll, pitch, yaw moments."""
    qs = (_prop("glider/qbar-psf"), _val(float(af.wing_area) / FT**2))
    b_ft, c_ft = _val(float(af.span) / FT), _val(float(af.chord) / FT)
    cos_a = "<cos><property>aero/alpha-rad</property></cos>"
    sin_a = "<sin><property>aero/alpha-rad</property></sin>"
    cl, cd, minus = _prop("glider/CL"), _prop("glider/CD"), _val(-1.0)
    forces = {  # X = qS(-CD cos a + CL sin a), Z = qS(-CD sin a - CL cos a)
        "X": _prod(*qs, _sum(_prod(minus, cd, cos_a), _prod(cl, sin_a))),
        "Y": _prod(*qs, _prop("glider/CY")),
        "Z": _prod(*qs, _sum(_prod(minus, cd, sin_a), _prod(minus, cl, cos_a))),
        "ROLL": _prod(*qs, b_ft, _prop("glider/Cl")),
        "PITCH": _prod(*qs, c_ft, _prop("glider/Cm")),
        "YAW": _prod(*qs, b_ft, _prop("glider/Cn")),
    }
    return "".join(
        f'<axis name="{axis}">{_function(f"aero/force-{axis}", body)}</axis>\n'
        for axis, body in forces.items()
    )


def _planet_xml() -> str:
    """A non-rotating sphere of radius PLANET_RADIUS_M; gravity GM / r^2 equals
    STANDARD_GRAVITY at REFERENCE_HEIGHT_M above it."""
    r_ft = PLANET_RADIUS_M / FT
    gm = STANDARD_GRAVITY / FT * (r_ft + REFERENCE_HEIGHT_M / FT) ** 2
    return (f'<planet name="flat">'
            f'<semimajor_axis unit="FT">{r_ft!r}</semimajor_axis>'
            f'<semiminor_axis unit="FT">{r_ft!r}</semiminor_axis>'
            f'<rotation_rate unit="RAD/SEC">0.0</rotation_rate>'
            f'<GM unit="FT3/SEC2">{gm!r}</GM><J2>0.0</J2></planet>\n')


def aircraft_xml(af) -> str:
    """The JSBSim aircraft file (text) of a ``glider_jax.Airframe``.

    Inertia in slug ft^2 with ``negated_crossproduct_inertia="false"``: JSBSim's
    ixz is then +integral(x z dm), so its body tensor has -ixz off the diagonal,
    as ``Airframe.inertia`` has (the structural frame's x aft, z up flips both).
    """
    def num(x) -> str:
        return repr(float(x))

    i_unit = SLUG * FT**2
    origin = "<x>0.0</x><y>0.0</y><z>0.0</z>"
    surfaces = "".join(f'<property value="0.0">{p}</property>\n'
                       for p in SURFACE_PROPERTIES)
    return f"""<?xml version="1.0"?>
<fdm_config name="{AIRCRAFT_NAME}" version="2.0" release="ALPHA">
{_planet_xml()}<metrics>
<wingarea unit="FT2">{num(af.wing_area / FT**2)}</wingarea>
<wingspan unit="FT">{num(af.span / FT)}</wingspan>
<chord unit="FT">{num(af.chord / FT)}</chord>
<location name="AERORP" unit="IN">{origin}</location>
<location name="EYEPOINT" unit="IN">{origin}</location>
<location name="VRP" unit="IN">{origin}</location>
</metrics>
<mass_balance negated_crossproduct_inertia="false">
<ixx unit="SLUG*FT2">{num(af.ixx / i_unit)}</ixx>
<iyy unit="SLUG*FT2">{num(af.iyy / i_unit)}</iyy>
<izz unit="SLUG*FT2">{num(af.izz / i_unit)}</izz>
<ixz unit="SLUG*FT2">{num(af.ixz / i_unit)}</ixz>
<emptywt unit="LBS">{num(af.mass / LBM)}</emptywt>
<location name="CG" unit="IN">{origin}</location>
</mass_balance>
<ground_reactions/>
<propulsion/>
<aerodynamics>
{surfaces}{_coefficients_xml(af)}{_axes_xml(af)}</aerodynamics>
</fdm_config>
"""


def write_aircraft(af, root) -> Path:
    """Write ``root/aircraft/<name>/<name>.xml`` for ``af``; return ``root``."""
    folder = Path(root) / "aircraft" / AIRCRAFT_NAME
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{AIRCRAFT_NAME}.xml").write_text(aircraft_xml(af))
    return Path(root)


def _set_surfaces(fdm, row) -> None:
    for name, value in zip(SURFACE_PROPERTIES, row, strict=True):
        fdm[name] = float(value)


def _set_initial_state(fdm, state) -> None:
    """ic/ properties from a FlightState (one glider, SI): attitude first, then the
    ground-relative body velocity, so that JSBSim keeps u, v, w as given."""
    pos, vel, euler, rates = (np.asarray(a, dtype=np.float64) for a in (
        state.pos_ned, state.vel_body, state.euler, state.rates))
    radius = PLANET_RADIUS_M + REFERENCE_HEIGHT_M
    fdm["ic/lat-gc-rad"] = pos[0] / radius
    fdm["ic/long-gc-rad"] = pos[1] / radius
    fdm["ic/h-sl-ft"] = -pos[2] / FT
    for name, angle in zip(("phi", "theta", "psi-true"), euler, strict=True):
        fdm[f"ic/{name}-rad"] = angle
    for name, v in zip("uvw", vel, strict=True):
        fdm[f"ic/{name}-fps"] = v / FT
    for name, rate in zip("pqr", rates, strict=True):
        fdm[f"ic/{name}-rad_sec"] = rate


def start_jsbsim(root, state, surfaces, wind_ned=(0.0, 0.0, 0.0)):
    """A JSBSim FGFDMExec at ``state`` (FlightState of one glider) in a uniform
    wind (NED, m/s), with the surfaces (de, da, dr) in rad.

    JSBSim's ic/vw-*-fps are read-only (run_ic derives the wind from ic/vt-fps,
    alpha and beta against the ground speed), so the wind goes into
    atmosphere/wind-*-fps after run_ic; ``fly_jsbsim`` then recomputes the forces
    and restarts the integrators before the first step.
    """
    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    if not fdm.load_model(AIRCRAFT_NAME):
        raise RuntimeError(f"JSBSim could not load {AIRCRAFT_NAME} from {root}")
    fdm.set_dt(JSBSIM_DT)
    fdm["simulation/gravity-model"] = 0  # central GM/r^2, no J2
    _set_surfaces(fdm, surfaces)
    _set_initial_state(fdm, state)
    if not fdm.run_ic():
        raise RuntimeError("JSBSim run_ic failed")
    for name, w in zip(("north", "east", "down"), wind_ned, strict=True):
        fdm[f"atmosphere/wind-{name}-fps"] = float(w) / FT
    return fdm


def read_state(fdm) -> np.ndarray:
    """(4, 3) array: NED position (m), body velocity (m/s), Euler angles (rad),
    body rates (rad/s). Position: arc length from (0, 0) at the reference height
    and height above the planet, flat-Earth NED to O(track * dh / R)."""
    radius = PLANET_RADIUS_M + REFERENCE_HEIGHT_M
    pos = (fdm["position/lat-gc-rad"] * radius,
           fdm["position/long-gc-rad"] * radius,
           -fdm["position/h-sl-ft"] * FT)
    vel = tuple(fdm[f"velocities/{c}-fps"] * FT for c in "uvw")
    euler = tuple(fdm[f"attitude/{c}-rad"] for c in ("phi", "theta", "psi"))
    rates = tuple(fdm[f"velocities/{c}-rad_sec"] for c in "pqr")
    return np.array([pos, vel, euler, rates], dtype=np.float64)


def _set_integrators(fdm, kind: int) -> None:
    for name in INTEGRATOR_PROPERTIES:
        fdm[name] = kind


def _apply_inputs(fdm, row) -> None:
    """Set the surfaces and recompute the forces without advancing time.

    JSBSim runs Propagate before the forces, so a new input would otherwise act
    one step late.
    """
    _set_surfaces(fdm, row)
    fdm.suspend_integration()
    fdm.run()
    fdm.resume_integration()


def _run(fdm, steps: int, restart: bool) -> None:
    """``steps`` JSBSim steps; after a jump in the inputs, the first ones Euler.

    Adams-Bashforth 4 would mix the derivatives from before the jump into the
    next three steps, which acts as a 0.5 ms shift of the jump (0.5 dt times the
    jump in the derivative). Without the restart the 10 s doublet differed from
    glider_jax by 0.022 deg/s and 2.2 cm, the updraft glide by 1 mm; with it, by
    0.0015 deg/s and 0.01 mm, and 0.09 mm. RESTART_STEPS Euler steps refill the
    history from after the jump (Euler's own error: 0.5 dt^2 per step).
    """
    first = min(steps, RESTART_STEPS) if restart else 0
    if first:
        _set_integrators(fdm, INTEGRATOR_EULER)
        for _ in range(first):
            fdm.run()
    _set_integrators(fdm, INTEGRATOR_AB4)
    for _ in range(steps - first):
        fdm.run()


def fly_jsbsim(fdm, surfaces, dt: float) -> np.ndarray:
    """Hold each row (de, da, dr) of ``surfaces`` (T, 3) for ``dt`` s; return the
    states (T + 1, 4, 3) as ``read_state`` gives them, the initial one first.

    The first row always restarts the integrators: the wind of ``start_jsbsim``
    came after run_ic had filled their history.
    """
    steps = round(dt / JSBSIM_DT)
    if abs(steps * JSBSIM_DT - dt) > 1e-9:
        raise ValueError(f"dt = {dt} s is not a multiple of {JSBSIM_DT} s")
    out = [read_state(fdm)]
    applied = None
    for row in np.asarray(surfaces, dtype=np.float64):
        restart = applied is None or not np.array_equal(row, applied)
        if restart:
            _apply_inputs(fdm, row)
            applied = row
        _run(fdm, steps, restart)
        out.append(read_state(fdm))
    return np.stack(out)
