"""The lawn's ground: a MuJoCo height field with small, seeded, Gaussian-correlated roughness.

Heights are a zero-mean Gaussian random field with sample rms ``SurfaceConfig.roughness_m``
and Gaussian autocorrelation ``exp(-d^2 / (2 l^2))``, ``l = correlation_m``: white noise from
``stream(seed, "surface")`` smoothed by a Gaussian kernel of standard deviation ``l/sqrt(2)``.
Roughness 0 gives an exactly flat ground. The mean surface is the world plane z = 0.
Grid rows run along world y (North), columns along x (East), as in MuJoCo's ``hfield_data``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bench.rng import stream
from bench.scenario import SurfaceConfig

#: Depth of the height field's solid base below its lowest point, m.
BASE_DEPTH = 0.5
#: Elevation scale used for a flat ground (MuJoCo needs a positive one), m.
FLAT_ELEVATION = 0.001
#: Margin of ground around the course, m.
GROUND_MARGIN = 8.0


def ground_box(course_xy: NDArray[np.float64]) -> tuple[tuple[float, float], tuple[float, float]]:
    """Centre and half extents (m) of the ground under a course's centre line ``(n, 2)``."""
    lo, hi = course_xy.min(axis=0), course_xy.max(axis=0)
    c, h = (lo + hi) / 2.0, (hi - lo) / 2.0 + GROUND_MARGIN
    return (float(c[0]), float(c[1])), (float(h[0]), float(h[1]))


def grid_shape(resolution_m: float, half_extent: tuple[float, float]) -> tuple[int, int]:
    """Rows and columns of a grid of spacing ``resolution_m`` covering ``+- half_extent``."""
    ncol = int(math.ceil(2.0 * half_extent[0] / resolution_m)) + 1
    nrow = int(math.ceil(2.0 * half_extent[1] / resolution_m)) + 1
    return nrow, ncol


@dataclass(frozen=True)
class Ground:
    """A height-field grid centred at (``center_x``, ``center_y``), half extents, spacing (m)."""

    heights: NDArray[np.float64]  # (nrow, ncol), m above the mean surface
    center_x: float
    center_y: float
    half_x: float
    half_y: float
    spacing: float

    @property
    def elevation(self) -> float:
        """MuJoCo elevation scale ``hfield_size[2]``: the height range, m."""
        span = float(self.heights.max() - self.heights.min())
        return span if span > 0.0 else FLAT_ELEVATION

    @property
    def z_offset(self) -> float:
        """Height of the grid's zero level (its lowest point), m: the hfield geom's z."""
        return float(self.heights.min())

    @property
    def hfield_size(self) -> tuple[float, float, float, float]:
        """MuJoCo ``hfield size``: (half x, half y, elevation, base depth)."""
        return (self.half_x, self.half_y, self.elevation, BASE_DEPTH)

    def hfield_data(self) -> NDArray[np.float32]:
        """Heights normalised to [0, 1] for ``model.hfield_data``, flattened row-major."""
        return ((self.heights - self.z_offset) / self.elevation).astype(np.float32).ravel()

    def height_at(self, x: float, y: float) -> float:
        """Bilinear height (m) of the grid at world (x, y)."""
        nrow, ncol = self.heights.shape
        c = (x - self.center_x + self.half_x) / self.spacing
        r = (y - self.center_y + self.half_y) / self.spacing
        c0 = min(max(int(math.floor(c)), 0), ncol - 2)
        r0 = min(max(int(math.floor(r)), 0), nrow - 2)
        fc, fr = c - c0, r - r0
        h = self.heights
        return float(
            (1 - fr) * ((1 - fc) * h[r0, c0] + fc * h[r0, c0 + 1])
            + fr * ((1 - fc) * h[r0 + 1, c0] + fc * h[r0 + 1, c0 + 1])
        )


def make_ground(
    config: SurfaceConfig, center: tuple[float, float], half_extent: tuple[float, float], seed: int
) -> Ground:
    """Ground covering ``center +- half_extent`` (m), its grid spacing exactly ``resolution_m``."""
    res = config.resolution_m
    nrow, ncol = grid_shape(res, half_extent)
    heights = np.zeros((nrow, ncol))
    if config.roughness_m > 0.0:
        noise = stream(seed, "surface").standard_normal((nrow, ncol))
        sigma_cells = config.correlation_m / (math.sqrt(2.0) * res)
        h = ndimage.gaussian_filter(noise, sigma=sigma_cells, mode="wrap")
        h -= h.mean()
        heights = h * (config.roughness_m / h.std())
    return Ground(
        heights=heights,
        center_x=float(center[0]),
        center_y=float(center[1]),
        half_x=(ncol - 1) * res / 2.0,
        half_y=(nrow - 1) * res / 2.0,
        spacing=res,
    )
