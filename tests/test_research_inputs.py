"""The research probes read the committed files they name, inside the repository,
and those files cover what the probes fly (research/README.md)."""

from __future__ import annotations

from pathlib import Path

from research import alpha_protection_probe, real_air_probe

ROOT = Path(__file__).resolve().parents[1]


def test_the_probes_reference_is_a_committed_file_of_this_checkout():
    for probe in (alpha_protection_probe, real_air_probe):
        path = probe.OPTIMUM.resolve()
        assert path.is_relative_to(ROOT) and path.is_file(), path


def test_the_reference_covers_every_condition_the_probes_fly():
    """A reference per start (eight) for each condition; the alpha probe's five
    means are finite and the real-air probe has a row for every start."""
    b2 = real_air_probe.b2_table()
    assert set(alpha_protection_probe.NAMES) <= set(b2)
    assert all(len(r) == 8 and (r != 0).all() for r in b2.values())
    means = alpha_protection_probe.b2_means()
    assert all(abs(v) < 1e4 and v == v for v in means.values())
