"""Fixtures of the DEM tests; the small scenes themselves live in ``_dem_scenes``."""

import pytest

from _dem_scenes import mini_cell


@pytest.fixture
def cell_state():
    return mini_cell()
