"""sweeps.spec imports no simulator, so it keeps copies of a few of glider_jax's
constants: each copy equals its original."""

from __future__ import annotations

import dataclasses

import glider_jax
from agents.td3.validate import ACTORS
from glider_jax import memory
from sweeps import spec


def test_cue_names_are_the_simulators():
    assert spec.CUE_NAMES == glider_jax.CUE_NAMES
    assert spec.ALL_CUES == glider_jax.CUE_NAMES


def test_max_memory_frames_is_cue_memorys_limit():
    assert spec.MAX_MEMORY_FRAMES == memory.MAX_FRAMES


def test_actors_are_td3s():
    assert spec.ACTORS == ACTORS


def test_paper_updraft_is_gaussian_updrafts_defaults():
    fields = {f.name: getattr(glider_jax.GaussianUpdraft(), f.name)
              for f in dataclasses.fields(glider_jax.GaussianUpdraft)}
    assert spec.PAPER_UPDRAFT == fields


def test_the_paper_preset_is_study_specs_defaults():
    """StudySpec's defaults are the one set; the other presets change a few."""
    assert spec.PRESETS["paper"] == spec.StudySpec()
    assert spec.preset("tiny").eval_starts == (0, 4)
    assert spec.FULL_PRESETS["tiny"].group == spec.FULL_PRESETS["full"].group == "B1"
