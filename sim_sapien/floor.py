"""Decompose the floor rectangle minus convex cut-outs (holes, spills) into convex pieces.

Vertical-strip (trapezoidal) decomposition: between consecutive x breakpoints every convex
cut-out's cross-section is bounded by two straight edges, so each gap between cut-outs in
a strip is a convex quadrilateral. Exact for any convex polygons that do not overlap.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from bt_envtool.geometry import FloatArray, counter_clockwise

_EPS = 1e-9


def _y_range_at(poly: FloatArray, x: float) -> tuple[float, float] | None:
    """The [ymin, ymax] of a convex polygon's cross-section at ``x`` (None when outside)."""
    ys: list[float] = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        lo, hi = sorted((a[0], b[0]))
        if lo - _EPS <= x <= hi + _EPS:
            if abs(b[0] - a[0]) < _EPS:
                ys.extend((a[1], b[1]))
            else:
                t = (x - a[0]) / (b[0] - a[0])
                ys.append(a[1] + t * (b[1] - a[1]))
    if not ys:
        return None
    return (min(ys), max(ys))


def floor_pieces(size: tuple[float, float], cutouts: Sequence[Sequence[Sequence[float]]]) -> list[FloatArray]:
    """Convex polygons (CCW, Nx2) tiling ``[0,sx] x [0,sy]`` minus the convex ``cutouts``."""
    sx, sy = size
    polys = [counter_clockwise(np.asarray(c, dtype=float)) for c in cutouts]
    xs = {0.0, float(sx)}
    for p in polys:
        xs.update(float(np.clip(v, 0.0, sx)) for v in p[:, 0])
    breaks = sorted(xs)
    pieces: list[FloatArray] = []
    for x0, x1 in itertools.pairwise(breaks):
        if x1 - x0 < _EPS:
            continue
        xm = 0.5 * (x0 + x1)
        # Cut-outs crossing this strip, ordered by their mid-strip position.
        inside = []
        for p in polys:
            if p[:, 0].min() < xm < p[:, 0].max():
                r0, r1 = _y_range_at(p, x0 + 1e-7), _y_range_at(p, x1 - 1e-7)
                if r0 is not None and r1 is not None:
                    inside.append((r0, r1))
        inside.sort(key=lambda r: r[0][0] + r[1][0])
        lower0, lower1 = 0.0, 0.0
        for (a0, b0), (a1, b1) in inside:
            _append_quad(pieces, x0, x1, lower0, lower1, max(a0, 0.0), max(a1, 0.0))
            lower0, lower1 = min(b0, sy), min(b1, sy)
        _append_quad(pieces, x0, x1, lower0, lower1, sy, sy)
    return pieces


def _append_quad(out: list[FloatArray], x0: float, x1: float, lo0: float, lo1: float, hi0: float, hi1: float) -> None:
    pts = [(x0, lo0), (x1, lo1), (x1, hi1), (x0, hi0)]
    uniq: list[tuple[float, float]] = []
    for p in pts:
        if not uniq or np.hypot(p[0] - uniq[-1][0], p[1] - uniq[-1][1]) > 1e-7:
            uniq.append(p)
    if len(uniq) > 1 and np.hypot(uniq[0][0] - uniq[-1][0], uniq[0][1] - uniq[-1][1]) <= 1e-7:
        uniq.pop()
    if len(uniq) < 3:
        return
    poly = np.array(uniq, dtype=float)
    area = 0.5 * abs(np.dot(poly[:, 0], np.roll(poly[:, 1], -1)) - np.dot(poly[:, 1], np.roll(poly[:, 0], -1)))
    if area > 1e-8:
        out.append(counter_clockwise(poly))


def prism_mesh(polygon: FloatArray, z0: float, z1: float) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """A closed prism over a convex CCW polygon between heights z0 < z1.

    Returns (vertices, triangles, normals) with flat-shaded faces (vertices duplicated per face).
    """
    n = len(polygon)
    verts: list[tuple[float, float, float]] = []
    tris: list[tuple[int, int, int]] = []
    norms: list[tuple[float, float, float]] = []

    def face(points: list[tuple[float, float, float]], normal: tuple[float, float, float]) -> None:
        base = len(verts)
        verts.extend(points)
        norms.extend([normal] * len(points))
        for i in range(1, len(points) - 1):
            tris.append((base, base + i, base + i + 1))

    face([(float(x), float(y), z1) for x, y in polygon], (0.0, 0.0, 1.0))
    face([(float(x), float(y), z0) for x, y in polygon[::-1]], (0.0, 0.0, -1.0))
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        e = b - a
        length = float(np.hypot(e[0], e[1]))
        normal = (float(e[1] / length), float(-e[0] / length), 0.0)
        face([(a[0], a[1], z0), (b[0], b[1], z0), (b[0], b[1], z1), (a[0], a[1], z1)], normal)
    return np.array(verts, dtype=float), np.array(tris, dtype=np.uint32), np.array(norms, dtype=float)
