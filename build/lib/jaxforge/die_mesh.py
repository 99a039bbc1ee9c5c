"""Die geometry as meshes for viewers: the zero level set of a die's signed distance, as line segments in 2D and
quadrilaterals in 3D, in the die's own frame (a die at offset ``o`` has its mesh's points moved by ``o``).

2D: the SDF sampled on a grid of ``spacing`` is contoured at zero (contourpy, matplotlib's contouring).
3D: the faces between grid cells inside and outside the die (SDF at the cell centres) are kept, and their
corners projected onto the surface along the SDF's gradient (two Newton steps); the surface is within a small
fraction of ``spacing`` of the true one, with edges and corners rounded at that scale. Only the part of the
die within ``region`` is meshed (dies are often larger than the domain they bound); the region's faces close
the mesh where it cuts the die.
"""

from __future__ import annotations

import contourpy
import jax
import jax.numpy as jnp
import numpy as np

from jaxforge.geometry import Shape, batched_sdf


def _axes(lo, hi, spacing: float) -> list[np.ndarray]:
    return [np.linspace(a, b, max(int(np.ceil((b - a) / spacing)), 1) + 1) for a, b in zip(lo, hi)]


def _clip(shape: Shape, region, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = (np.asarray(c, float) for c in shape.bounds())
    rlo, rhi = (np.asarray(c, float) for c in region)
    return np.maximum(lo - spacing, rlo), np.minimum(hi + spacing, rhi)


def die_mesh(shape: Shape, region, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """``(points, cells)`` of the surface of ``shape`` within ``region`` ``(lo, hi)``: points ``(P, dim)`` [m]
    and cells ``(C, 2)`` (2D segments) or ``(C, 4)`` (3D quadrilaterals) indexing them; empty if none."""
    lo, hi = _clip(shape, region, spacing)
    dim = lo.size
    if np.any(hi <= lo):
        return np.zeros((0, dim)), np.zeros((0, 2 if dim == 2 else 4), np.int64)
    sdf = batched_sdf(shape)
    if dim == 2:
        u, w = _axes(lo, hi, spacing)
        uu, ww = np.meshgrid(u, w, indexing="xy")
        pts = jnp.asarray(np.stack([uu.ravel(), ww.ravel()], -1))
        phi = np.asarray(sdf(pts), float).reshape(uu.shape)
        # Outside counts beyond the region, so that the outline of a die the region cuts closes along its edge.
        phi = np.pad(phi, 1, constant_values=1.0)
        u = np.concatenate([[u[0] - spacing], u, [u[-1] + spacing]])
        w = np.concatenate([[w[0] - spacing], w, [w[-1] + spacing]])
        lines = contourpy.contour_generator(u, w, phi).lines(0.0)
        points, cells, n = [], [], 0
        for line in lines:
            line = np.clip(line, lo, hi)
            closed = len(line) > 2 and np.array_equal(line[0], line[-1])
            line = line[:-1] if closed else line
            points.append(line)
            idx = np.arange(n, n + len(line))
            cells.append(np.stack([idx, np.roll(idx, -1)], -1) if closed else np.stack([idx[:-1], idx[1:]], -1))
            n += len(line)
        if not points:
            return np.zeros((0, 2)), np.zeros((0, 2), np.int64)
        return np.concatenate(points), np.concatenate(cells).astype(np.int64)
    return _surface(shape, sdf, lo, hi, spacing)


def _surface(shape: Shape, sdf, lo, hi, spacing: float):
    nodes = _axes(lo, hi, spacing)
    centres = [0.5 * (a[1:] + a[:-1]) for a in nodes]
    grid = np.stack(np.meshgrid(*centres, indexing="ij"), -1)
    inside = np.asarray(sdf(jnp.asarray(grid.reshape(-1, 3))) < 0.0).reshape(grid.shape[:3])
    inside = np.pad(inside, 1, constant_values=False)
    shape_n = tuple(len(a) for a in nodes)
    quads = []
    for axis in range(3):
        a, b = np.swapaxes(inside, 0, axis)[:-1], np.swapaxes(inside, 0, axis)[1:]
        faces = np.argwhere(np.swapaxes(a != b, 0, axis))
        if not faces.size:
            continue
        # Padded cell pair (i, i+1) along ``axis`` shares the face at node index i along it; the other two
        # axes' padded cell index j is the cell j - 1, spanned by nodes j - 1 and j.
        base = faces.copy()
        others = [k for k in range(3) if k != axis]
        base[:, others] -= 1
        corners = []
        for d1, d2 in ((0, 0), (1, 0), (1, 1), (0, 1)):
            c = base.copy()
            c[:, others[0]] += d1
            c[:, others[1]] += d2
            corners.append(np.ravel_multi_index(tuple(c.T), shape_n))
        quads.append(np.stack(corners, -1))
    if not quads:
        return np.zeros((0, 3)), np.zeros((0, 4), np.int64)
    quads = np.concatenate(quads)
    used, cells = np.unique(quads, return_inverse=True)
    points = np.stack(np.unravel_index(used, shape_n), -1)
    points = np.stack([nodes[k][points[:, k]] for k in range(3)], -1)
    on_region_face = np.any(np.isclose(points, lo) | np.isclose(points, hi), -1)
    normal = jax.vmap(shape.normal)
    p = jnp.asarray(points)
    for _ in range(2):
        p = p - sdf(p)[:, None] * normal(p)
    # Points on the region's faces stay there: the cut is flat.
    points = np.where(on_region_face[:, None], points, np.clip(np.asarray(p, float), lo, hi))
    return points, cells.reshape(-1, 4).astype(np.int64)


__all__ = ["die_mesh"]
