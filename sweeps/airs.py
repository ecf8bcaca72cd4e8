"""Every air the study knows, in one table: each entry can be trained in
(StudySpec.air, sweeps.recipe.training_env) and flown in (S5's conditions,
glider-sweep robust --conditions, evaluate --air).

An entry's ``changes(key)`` gives the EnvParams changes of one flight (S5 draws
one key per evaluation start, so every pilot from a start meets the same
frozen air) or of one training episode (glider_jax.condition_env draws a key
per episode). The drawn airs ("varied", "real") train in envs of their own,
which also ramp the difficulty or show the critic the drawn air; flown, they
are one draw of their mixture per start at full difficulty.

This module imports the simulator only inside ``changes``, so that the command
line lists the airs without importing JAX. Every number and its source is in
the entry's description; docs/study.md, S5, tabulates them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from sweeps.errors import UsageError


@dataclass(frozen=True)
class Air:
    """A named air: what it is, and its EnvParams changes from a key."""

    name: str
    what: str
    changes: Callable[[object], dict]
    #: Whether B2's open-loop bound differs from the paper's air (cue noise
    #: leaves the air, and so the bound, as it is).
    own_optimum: bool = True
    #: The version of the air the entry draws: raised whenever the same key
    #: draws other air, so that B2 found in an older folder's air is not
    #: reused (glider-sweep robust --optimum-from checks it; folders that
    #: predate the field drew version 1).
    air_version: int = 1


#: Modes of flown turbulence (S5's; training's real air draws
#: sweeps.recipe.REAL_AIR_MODES). Every cue's statistics are the cut spectrum's
#: whatever the count (glider_jax.turbulence); 64 keep B2's gradient descent
#: through the field to about 15 minutes a condition on a 2-core CPU.
TURBULENCE_MODES = 64


def _paper(key) -> dict:
    from glider_jax import GaussianUpdraft

    return {"updraft": GaussianUpdraft()}


def _gedeon(key) -> dict:
    from glider_jax.thermals import GedeonUpdraft

    return {"updraft": GedeonUpdraft(w0=8.0, radius=50.0)}


def _allen(start_altitude: float | None) -> Callable[[object], dict]:
    def changes(key) -> dict:
        from glider_jax.allen import AllenUpdraft

        out = {"updraft": AllenUpdraft()}
        return out if start_altitude is None else {**out,
                                                   "start_altitude": start_altitude}
    return changes


def _thermals(x, y, w0, radius, east=0.0, drift="none") -> Callable[[object], dict]:
    def changes(key) -> dict:
        import numpy as np

        from glider_jax.thermals import ThermalField

        return {"updraft": ThermalField(
            x_c=np.array(x, float), y_c=np.array(y, float), w0=np.array(w0, float),
            radius=np.array(radius, float), east=east, drift=drift)}
    return changes


def _sheared(**kwargs) -> Callable[[object], dict]:
    def changes(key) -> dict:
        from glider_jax.shear import ShearedWind

        return {"updraft": ShearedWind(**kwargs)}
    return changes


def _turbulence(intensity: str) -> Callable[[object], dict]:
    def changes(key) -> dict:
        from glider_jax import GaussianUpdraft
        from glider_jax.turbulence import von_karman_turbulence

        return {"updraft": von_karman_turbulence(
            key, GaussianUpdraft(), intensity, n_modes=TURBULENCE_MODES)}
    return changes


def _noise(times: float) -> Callable[[object], dict]:
    def changes(key) -> dict:
        from glider_jax.varied_air import TYPICAL_CUE_NOISE

        return {"cue_noise_std": times * TYPICAL_CUE_NOISE}
    return changes


def _varied(key) -> dict:
    from glider_jax.varied_air import AirDistribution, draw_air

    air, noise = draw_air(AirDistribution(), key)
    return {"updraft": air, "cue_noise_std": noise}


def _real(key) -> dict:
    from glider_jax.real_air import RealAirDistribution, draw_real_air

    draw = draw_real_air(RealAirDistribution(turbulence_modes=TURBULENCE_MODES),
                         key, 1.0)
    return {"updraft": draw.air, "cue_noise_std": draw.noise_std,
            "start_altitude": draw.start_altitude}


#: Every air, in the order that gives each its key (sweeps.stages.robust's
#: condition_key folds in the index): S5's conditions, the retired ones, the
#: drawn airs. A new entry goes at the end, so no other air's key moves.
AIR_TABLE: tuple[Air, ...] = (
    Air("paper", "the paper's Gaussian, w0 8 m/s, spread 2500 m^2 (eq. 5)", _paper),
    Air("gedeon", "Gedeon 1973's bell with its sink ring, w0 8 m/s, R 50 m",
        _gedeon),
    Air("allen-100m", "Allen 2006, w* 2.06 m/s, z_i 1496.5 m, start at 100 m",
        _allen(None)),
    Air("allen-300m", "Allen 2006 as above, start at 300 m", _allen(300.0)),
    Air("two-thermals", "Gaussians 8 and 6 m/s, R 50 m, at (0, 0) and (120, 80) m",
        _thermals([0, 120], [0, 80], [8, 6], [50, 50])),
    Air("four-thermals", "Gaussians 8, 6, 5, 7 m/s, R 50, 45, 40, 55 m, at (0, 0), "
        "(120, 80), (-100, 100), (60, -130) m",
        _thermals([0, 120, -100, 60], [0, 80, 100, -130], [8, 6, 5, 7],
                  [50, 45, 40, 55])),
    Air("lean-power", "the paper's thermal rising at 8 m/s from a fixed source, "
        "leaning east in a wind that grows with height by the Hellmann power law "
        "(exponent 1/7, 3 m/s at 100 m): its core is 33 m downwind at 100 m and "
        "the air drifts through it",
        _sheared(u_ref=3.0, profile="power", carry="plume")),
    Air("shear-log", "the paper's thermal as a bubble carried east at the wind of "
        "100 m, in a log-law wind (roughness 0.03 m, 5 m/s at 100 m): above or "
        "below 100 m the air drifts through it",
        _sheared(u_ref=5.0, profile="log", carry="bubble", z_drift=100.0)),
    Air("turbulence-light", "the paper's thermal plus von Karman turbulence that "
        "varies in space (MIL-F-8785C light sigma_w and L_w at 100 m, 64 modes cut "
        "at the span; a frozen field per start)",
        _turbulence("light"), air_version=2),  # 2: modes in log-k bands
    Air("turbulence-moderate", "as above, moderate", _turbulence("moderate"),
        air_version=2),
    # NOISE_LOW: glider_jax.varied_air's TYPICAL_CUE_NOISE (about a hobby-grade
    # IMU, pitot and variometer)
    Air("noise-low", "the paper's air, white noise on every cue (NOISE_LOW)",
        _noise(1.0), own_optimum=False),
    Air("noise-high", "the paper's air, twice NOISE_LOW", _noise(2.0),
        own_optimum=False),
    # Retired: a bubble drifting with a uniform wind is the paper's task in the
    # bubble's frame (the glider drifts with it); flown by name only, so that
    # the folders that flew them redraw and resume.
    Air("wind-2", "the paper's thermal as a bubble drifting east with a 2 m/s wind",
        _thermals([0], [0], [8], [50], 2.0, "bubble")),
    Air("wind-4", "as wind-2 with 4 m/s", _thermals([0], [0], [8], [50], 4.0,
                                                   "bubble")),
    Air("varied", "varied air (glider_jax.varied_air, domain randomisation): "
        "Gaussian or Gedeon thermals drifting in wind, von Karman turbulence, cue "
        "noise; one draw per start", _varied),
    Air("real", "real air (glider_jax.real_air's mixture at full difficulty, 64 "
        "gust modes): 40 % the paper's air, else Allen, Gaussian or Gedeon "
        "thermals in wind (uniform or sheared, bubbles or plumes), von Karman "
        "turbulence and cue noise; one draw per start", _real),
)
NAMES: tuple[str, ...] = tuple(a.name for a in AIR_TABLE)
#: The airs S5 flies with --conditions all, in this order.
AIR_CONDITIONS: tuple[str, ...] = NAMES[:12]
#: Airs S5 no longer flies with 'all' (they tested nothing); flown by name only.
RETIRED_AIR_CONDITIONS: tuple[str, ...] = ("wind-2", "wind-4")
#: The airs drawn anew per training episode by a mixture of their own.
DRAWN_AIRS: tuple[str, ...] = ("varied", "real")
#: Every air a study may train in or fly in (StudySpec.air; robust
#: --conditions also takes the retired ones): the paper's, the drawn airs,
#: then S5's others.
AIRS: tuple[str, ...] = ("paper", *DRAWN_AIRS, *AIR_CONDITIONS[1:])


def air(name: str, field: str = "air", retired: bool = True) -> Air:
    """The entry called ``name``; a UsageError naming ``field`` and the allowed
    names otherwise (the retired ones only where ``retired``)."""
    allowed = AIRS + (RETIRED_AIR_CONDITIONS if retired else ())
    if name not in allowed:
        raise UsageError(f"{field} {name!r} is unknown; allowed: "
                         + ", ".join(AIRS))
    return AIR_TABLE[NAMES.index(name)]


__all__ = ["AIRS", "AIR_CONDITIONS", "AIR_TABLE", "DRAWN_AIRS", "NAMES",
           "RETIRED_AIR_CONDITIONS", "TURBULENCE_MODES", "Air", "air"]
