"""Shared fixtures and registries (cf. diffrax's test helpers)."""

from __future__ import annotations

import numpy as np
import pytest

import kneedyn
from kneedyn.presets import available_presets

ALL_PRESETS = available_presets()


def all_loads():
    """Every load kind, as used by invariant tests."""
    return {
        "rect": kneedyn.RectangularPulse(60.0, 0.05),
        "expsine": kneedyn.ExpSinePulse(60.0, 0.05),
        "table": kneedyn.TabulatedLoad((0.0, 0.02, 0.04, 0.06), (0.0, 80.0, 40.0, 0.0)),
    }


@pytest.fixture(scope="session")
def paper_model() -> kneedyn.KneeModel:
    return kneedyn.load_preset("moeinzadeh1983")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(19830401)
