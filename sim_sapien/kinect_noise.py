"""A Kinect-like depth sensor: the measured noise of a structured-light camera applied to a
rendered frame (numpy and OpenCV; the world applies it, the robot cannot turn it off).

What the renderer gives is exact to the float. A Kinect (v1) is not:

* **axial noise**: Gaussian along the ray, sigma(z) = 1.2 mm + 1.9 mm/m^2 x (z - 0.4 m)^2
  (Nguyen, Izadi and Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction
  and Tracking", 3DIMPVT 2012; for surfaces 10-60 degrees off the ray): 1.4 mm at 1 m,
  14 mm at 3 m, 41 mm at 5 m;
* **lateral noise at depth edges**: a pixel on a depth discontinuity takes the depth of a
  neighbour about one pixel away (sigma 0.8 px, Nguyen et al.); on smooth surfaces the
  effect is already inside the axial figure, so it is applied at edges only;
* **disparity quantisation**: depth comes from a disparity d = f b / z (IR focal length
  f ~ 580 px, projector-camera baseline b ~ 7.5 cm) measured in 1/8 pixel: z is rounded
  to the nearest 1/8-px disparity (steps of 2.6 cm at 3 m, 7.2 cm at 5 m);
* **missing depth**: no return closer than ``min_range``, farther than ``max_range``, or
  where the ray meets the surface at a grazing angle under ``grazing_deg`` (the angle
  between the ray and the surface plane, from normals of the exact depth image: each
  pixel's neighbours on its own side of a depth edge, so edges do not count as grazing);
* **mild RGB noise**: Gaussian, ``rgb_sigma`` levels of 255 per channel (one seeded
  pattern per run, shifted at random each frame).

:func:`corrupt_depth` and :func:`corrupt_rgb` are pure given their generator;
:class:`KinectSensor` draws one generator per frame from the run's seed and the frame's
index, so a run's frames are the same for the same seed. Units: metres, pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from bt_envtool.robot import CameraIntrinsics

FloatImage = NDArray[np.float32]


@dataclass(frozen=True)
class KinectNoiseModel:
    """The sensor's parameters (defaults: Kinect v1 and Nguyen et al. 2012).

    Attributes:
        axial_base: sigma of the axial noise at its minimum [m].
        axial_quadratic: its growth [m per m^2] with (z - axial_z0)^2.
        axial_z0: depth of the minimum [m].
        lateral_px: sigma of the lateral shift at depth edges [px].
        edge_jump: a pixel is on an edge when its 3x3 neighbourhood spans more depth than
            this share of its own depth (or holds a pixel without depth).
        focal_px: focal length of the IR camera [px], for disparity.
        baseline: projector-camera baseline [m].
        subpixel: disparity resolution [px].
        min_range: no depth nearer than this [m].
        max_range: no depth beyond this [m].
        grazing_deg: no depth where ray and surface meet at less than this [deg].
        rgb_sigma: colour noise [levels of 255].
    """

    axial_base: float = 0.0012
    axial_quadratic: float = 0.0019
    axial_z0: float = 0.4
    lateral_px: float = 0.8
    edge_jump: float = 0.03
    focal_px: float = 580.0
    baseline: float = 0.075
    subpixel: float = 1.0 / 8.0
    min_range: float = 0.5
    max_range: float = 6.0
    grazing_deg: float = 10.0
    rgb_sigma: float = 2.0

    def axial_sigma(self, z: NDArray[np.floating]) -> NDArray[np.floating]:
        """sigma(z) [m] of the axial noise at depth ``z`` [m]."""
        return np.asarray(self.axial_base + self.axial_quadratic * (z - self.axial_z0) ** 2)

    def quantise(self, z: NDArray[np.floating]) -> NDArray[np.floating]:
        """Depth [m] rounded to the nearest ``subpixel`` disparity; 0 stays 0."""
        fb = self.focal_px * self.baseline
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = np.round(fb / z / self.subpixel) * self.subpixel
            out = np.where((z > 0) & (disparity > 0), fb / disparity, 0.0)
        return np.asarray(out)


def camera_points(depth: FloatImage, intrinsics: CameraIntrinsics) -> FloatImage:
    """(H, W, 3) points [m] in the optical frame (x right, y down, z forward) of a depth
    image (pixel centres at +0.5); rows of zero depth give (0, 0, 0)."""
    h, w = depth.shape
    u = (np.arange(w, dtype=np.float32) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(h, dtype=np.float32) + 0.5 - intrinsics.cy) / intrinsics.fy
    z = np.asarray(depth, dtype=np.float32)
    out = np.empty((h, w, 3), dtype=np.float32)  # written in place: no per-axis temporaries
    np.multiply(u[None, :], z, out=out[..., 0])
    np.multiply(v[:, None], z, out=out[..., 1])
    out[..., 2] = z
    return out


def world_points(depth: FloatImage, intrinsics: CameraIntrinsics, camera_to_world: NDArray[np.float64]) -> FloatImage:
    """(H, W, 3) world points [m] of a depth image seen from the optical frame
    ``camera_to_world`` (4x4); NaN where there is no depth."""
    pts = camera_points(depth, intrinsics) @ camera_to_world[:3, :3].T.astype(np.float32)
    pts += camera_to_world[:3, 3].astype(np.float32)
    pts[depth <= 0] = np.nan
    return np.asarray(pts, dtype=np.float32)


def _gradient(z: FloatImage, axis: int) -> FloatImage:
    """Per pixel, dz/du (``axis`` 1) or dz/dv (``axis`` 0) [m/px] to the neighbour on the
    same side of any depth edge: forward or backward, whichever changes less and has depth;
    NaN where neither has."""
    valid = z > 0
    diff = np.diff(z, axis=axis)
    pair = valid[:-1] & valid[1:] if axis == 0 else valid[:, :-1] & valid[:, 1:]
    diff = np.where(pair, diff, np.nan)
    pad = np.full((1, z.shape[1]) if axis == 0 else (z.shape[0], 1), np.nan, dtype=np.float32)
    fwd = np.concatenate([diff, pad], axis=axis)
    bwd = np.concatenate([pad, diff], axis=axis)
    with np.errstate(invalid="ignore"):
        use_bwd = np.isnan(fwd) | (np.abs(bwd) < np.abs(fwd))
    return np.asarray(np.where(use_bwd, bwd, fwd), dtype=np.float32)


def grazing_mask(depth: FloatImage, intrinsics: CameraIntrinsics, grazing_deg: float) -> NDArray[np.bool_]:
    """Pixels whose surface the ray meets at less than ``grazing_deg`` [deg]; pixels with
    no usable neighbour are not.

    The surface normal of a depth image z(u, v) seen through a pinhole (ray r = (x', y', 1),
    x' = (u + 0.5 - cx) / fx) is, up to scale, n = (-fx z_u, -fy z_v, fx x' z_u + fy y' z_v + z)
    with n . r = z, so the cosine between ray and normal is z / (|n| |r|); the grazing angle
    is 90 degrees minus that angle.
    """
    z = np.asarray(depth, dtype=np.float32)
    zu, zv = _gradient(z, 1), _gradient(z, 0)
    h, w = z.shape
    xp = ((np.arange(w, dtype=np.float32) + 0.5 - intrinsics.cx) / intrinsics.fx)[None, :]
    yp = ((np.arange(h, dtype=np.float32) + 0.5 - intrinsics.cy) / intrinsics.fy)[:, None]
    gu, gv = np.float32(intrinsics.fx) * zu, np.float32(intrinsics.fy) * zv
    nz = xp * gu + yp * gv + z
    with np.errstate(invalid="ignore"):
        cos_incidence = z / np.sqrt((gu * gu + gv * gv + nz * nz) * (xp * xp + yp * yp + 1.0))
        return np.asarray((z > 0) & (cos_incidence < math.sin(math.radians(grazing_deg))))


def _neighbourhood_span(depth: FloatImage) -> FloatImage:
    """Max minus min depth over each pixel's 3x3 neighbourhood; inf next to a pixel without depth."""
    kernel = np.ones((3, 3), np.uint8)
    z = np.ascontiguousarray(depth, dtype=np.float32)
    hi = cv2.dilate(z, kernel, borderType=cv2.BORDER_REPLICATE)
    lo = cv2.erode(np.where(z > 0, z, np.float32(np.inf)), kernel, borderType=cv2.BORDER_REPLICATE)
    return np.asarray(hi - lo, dtype=np.float32)


def corrupt_depth(
    depth: FloatImage, intrinsics: CameraIntrinsics, rng: np.random.Generator, model: KinectNoiseModel
) -> FloatImage:
    """The depth image [m] (0 = no return) as the Kinect would measure it (see the module docstring)."""
    z = np.asarray(depth, dtype=np.float32)
    h, w = z.shape
    grazing = grazing_mask(z, intrinsics, model.grazing_deg)
    # Lateral: edge pixels read a neighbour's depth (and its lack of one).
    edge = (z > 0) & (_neighbourhood_span(z) > model.edge_jump * z)
    rows, cols = np.nonzero(edge)
    shift = np.clip(np.rint(rng.normal(0.0, model.lateral_px, (2, len(rows)))), -2, 2).astype(int)
    lateral = z.copy()
    lateral[rows, cols] = z[np.clip(rows + shift[0], 0, h - 1), np.clip(cols + shift[1], 0, w - 1)]
    lateral[grazing] = 0.0
    # Axial noise, then the disparity's 1/8-px steps.
    noise = rng.standard_normal((h, w), dtype=np.float32)
    measured = lateral + noise * model.axial_sigma(lateral).astype(np.float32)
    measured = np.where(lateral > 0, measured, 0.0)
    out = model.quantise(measured).astype(np.float32)
    out[(out < model.min_range) | (out > model.max_range)] = 0.0
    return out


def rgb_noise_bank(shape: tuple[int, ...], rng: np.random.Generator, sigma: float) -> NDArray[np.int16]:
    """Gaussian colour noise [levels] for an image of ``shape`` (H, W, 3), rounded; a frame
    takes it shifted by a random offset (:func:`corrupt_rgb`), which costs a copy instead of
    a million Gaussian draws."""
    return np.asarray(np.rint(rng.normal(0.0, sigma, shape)), dtype=np.int16)


def corrupt_rgb(rgb: NDArray[np.uint8], rng: np.random.Generator, bank: NDArray[np.int16]) -> NDArray[np.uint8]:
    """Colour plus the noise ``bank`` (:func:`rgb_noise_bank`, same shape) rolled by a random
    offset drawn from ``rng``, clipped to [0, 255]."""
    dy, dx = (int(v) for v in rng.integers(0, rgb.shape[:2]))
    noisy = rgb.astype(np.int16) + np.roll(bank, (dy, dx), axis=(0, 1))
    return np.asarray(np.clip(noisy, 0, 255), dtype=np.uint8)


class KinectSensor:
    """The noise of one run's head camera: frame ``k`` of a run seeded ``seed`` always gets
    the same noise (a generator from ``(seed, k)``), whatever happened between frames."""

    def __init__(self, seed: int, model: KinectNoiseModel | None = None) -> None:
        self.model = model or KinectNoiseModel()
        self.seed = int(seed) % 2**32
        self.frames = 0
        self._bank: NDArray[np.int16] | None = None

    def reset(self, seed: int | None = None) -> None:
        """Start the frame count again (and take a new seed, if given)."""
        if seed is not None:
            self.seed = int(seed) % 2**32
            self._bank = None
        self.frames = 0

    def corrupt(
        self, depth: FloatImage, rgb: NDArray[np.uint8], intrinsics: CameraIntrinsics
    ) -> tuple[FloatImage, NDArray[np.uint8]]:
        """(depth [m], rgb) of the next frame as the sensor measures them."""
        if self._bank is None or self._bank.shape != rgb.shape:
            self._bank = rgb_noise_bank(rgb.shape, np.random.default_rng([self.seed, 2**31]), self.model.rgb_sigma)
        rng = np.random.default_rng([self.seed, self.frames])
        self.frames += 1
        return corrupt_depth(depth, intrinsics, rng, self.model), corrupt_rgb(rgb, rng, self._bank)
