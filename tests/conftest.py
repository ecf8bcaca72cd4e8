"""Shared fixtures for the glider_jax tests.

float64 is switched on only inside a test (``x64``) or a module (``x64_module``)
and restored afterwards, so it never leaks into other modules. ``ref`` gives
reference formulas written here from docs/airframe.md and the paper, independently of
glider_jax, for tests that must not take their expected values from the code
under test. ``tiny_run`` is the tiny preset of the study run end to end once per
session, shared by the sweeps tests (read only); ``paper_tiny_process`` and
``full_tiny_process`` are the paper's and B1's tiny presets run once per session
in a subprocess held to two cores (tests/tiny_runs.py), for the slow tests that
compare other runs with them.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

#: Standard gravity (3rd CGPM, 1901), m/s^2.
G = 9.80665
DEG = math.pi / 180.0


@pytest.fixture
def x64():
    """float64 for one test, restored afterwards."""
    with jax.enable_x64(True):
        yield


@pytest.fixture(scope="module")
def x64_module():
    """float64 for a whole module (and its module-scoped fixtures)."""
    with jax.enable_x64(True):
        yield


def dcm_body_to_ned(euler):
    """C_nb (..., 3, 3) of the 3-2-1 Euler angles (phi, theta, psi), any backend.

    Built as Rz(psi) Ry(theta) Rx(phi) from elementary rotations, so that it does
    not share the closed-form expression used in glider_jax.state.
    """
    xp = jnp if isinstance(euler, jax.Array) else np
    phi, theta, psi = euler[..., 0], euler[..., 1], euler[..., 2]
    one, zero = xp.ones_like(phi), xp.zeros_like(phi)

    def mat(rows):
        return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)

    cx, sx = xp.cos(phi), xp.sin(phi)
    cy, sy = xp.cos(theta), xp.sin(theta)
    cz, sz = xp.cos(psi), xp.sin(psi)
    rx = mat([[one, zero, zero], [zero, cx, -sx], [zero, sx, cx]])
    ry = mat([[cy, zero, sy], [zero, one, zero], [-sy, zero, cy]])
    rz = mat([[cz, -sz, zero], [sz, cz, zero], [zero, zero, one]])
    return rz @ ry @ rx


def gaussian_updraft(x, y, w0=8.0, xc=0.0, yc=0.0, spread=2500.0):
    """Paper eq. 5: V_w = w0 exp(-((x - xc)^2 + (y - yc)^2) / spread), m/s up."""
    xp = jnp if isinstance(x, jax.Array) else np
    return w0 * xp.exp(-((x - xc) ** 2 + (y - yc) ** 2) / spread)


def inertia_tensor(ixx, iyy, izz, ixz):
    """Body inertia tensor with the product Ixz = int(x z dm) (docs/airframe.md)."""
    return np.array([[ixx, 0.0, -ixz], [0.0, iyy, 0.0], [-ixz, 0.0, izz]])


def wingtips(pos, euler, span):
    """(left, right) wingtip positions in NED, at -+b/2 along body y."""
    y_axis = dcm_body_to_ned(euler)[..., :, 1]
    return pos - 0.5 * span * y_axis, pos + 0.5 * span * y_axis


def air_velocity_body(pos, vel_body, euler, **updraft):
    """Air-relative body velocity in the Gaussian updraft (wind = -V_w along z)."""
    xp = jnp if isinstance(pos, jax.Array) else np
    w = gaussian_updraft(pos[..., 0], pos[..., 1], **updraft)
    wind_ned = xp.stack([xp.zeros_like(w), xp.zeros_like(w), -w], axis=-1)
    c_bn = xp.swapaxes(dcm_body_to_ned(euler), -1, -2)
    return vel_body - (c_bn @ wind_ned[..., None])[..., 0]


@pytest.fixture(scope="session")
def ref():
    """Independent reference formulas (see the module docstring)."""
    return SimpleNamespace(
        G=G,
        DEG=DEG,
        dcm=dcm_body_to_ned,
        updraft=gaussian_updraft,
        inertia=inertia_tensor,
        wingtips=wingtips,
        air_velocity_body=air_velocity_body,
    )


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """The folder of ``glider-sweep paper --preset tiny``, run once per session.

    Tests must only read it (tests/test_sweeps.py checks it is left untouched by
    refused commands); a test that needs to change files works on a copy.
    """
    from sweeps.cli import main

    out = tmp_path_factory.mktemp("sweep") / "run"
    assert main(["paper", "--preset", "tiny", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="session")
def paper_tiny_process(tmp_path_factory):
    """The folder of ``glider-sweep paper --preset tiny`` in a subprocess on two
    cores, once per session (read only)."""
    from tiny_runs import tiny_run_folder

    return tiny_run_folder("paper", tmp_path_factory.mktemp("paper_tiny"))


@pytest.fixture(scope="session")
def full_tiny_process(tmp_path_factory):
    """The folder of ``glider-sweep full --preset tiny`` (B1) in a subprocess on
    two cores, once per session. Only test_full_study's resume test writes to it
    (its manifest); the others read it."""
    from tiny_runs import tiny_run_folder

    return tiny_run_folder("full", tmp_path_factory.mktemp("full_tiny"))


#: The session's shared runs: every test that reads one shares a worker under
#: pytest-xdist's ``--dist loadgroup``, so each run is made once.
SHARED_RUNS = ("tiny_run", "paper_tiny_process", "full_tiny_process")


def pytest_collection_modifyitems(config, items):
    """Under ``--dist loadgroup``, the tests that read one of SHARED_RUNS (the
    first they use) share one worker, so it is made once, not once per worker."""
    for item in items:
        used = [name for name in SHARED_RUNS
                if name in getattr(item, "fixturenames", ())]
        if used:
            item.add_marker(pytest.mark.xdist_group(used[0]))
