"""The dilation kernels: a footprint's kernel covers the rotated footprint, and the disc
test at a world point agrees with the disc kernel the configuration space is built with."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.kernels import dilate_disc, disc_cells, footprint_kernel

RES = 0.05
# A 1 m x 0.8 m board held 0.38..1.38 m ahead of the base centre, hands 6 cm outside its edges.
LOAD = ((0.38, -0.46), (1.38, -0.46), (1.38, 0.46), (0.38, 0.46))


def test_kernel_covers_the_rotated_rectangle() -> None:
    k = footprint_kernel(LOAD, math.pi / 2, RES)
    # Heading +y: the load lies 0.38..1.38 m ahead along +y, +-0.46 m across x.
    reach = k.shape[0] // 2
    rows, cols = np.nonzero(k)
    assert (rows - reach).max() * RES == pytest.approx(1.38, abs=0.06)
    assert (rows - reach).min() * RES == pytest.approx(0.38, abs=0.06)
    assert abs((cols - reach).min()) * RES == pytest.approx(0.46, abs=0.06)


@pytest.mark.parametrize("radius", [0.05, 0.3, 0.47])
def test_disc_cells_at_a_cell_centre_match_the_dilated_disc(radius: float) -> None:
    grid = GridSpec(0.0, 0.0, RES, 40, 40)
    centre = np.zeros(grid.shape, dtype=bool)
    centre[20, 20] = True
    xy = grid.cell_to_world(20, 20)
    assert np.array_equal(disc_cells(grid, xy, radius), dilate_disc(centre, radius, RES, outside=False))
