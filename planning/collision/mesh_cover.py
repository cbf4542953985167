"""Tight sphere covers of triangle meshes: centres inside the body, radii just above the
inscribed distance.

A sphere about a centre c inside the body, at distance d(c) from the surface, with radius
``r = d(c) + tolerance`` pokes out of the body by at most ``tolerance``. Such a sphere covers the
surface patch around its touching points, and the cover is the greedy selection of such
spheres (and small surface spheres where the body is too thin) that contains every triangle.

Construction (soundness never depends on steps 2-3, only tightness does):

1. Triangles are split (longest-edge bisection) into pieces with edges <= ``PIECE``
   tolerances. A sphere *covers* a piece when the piece's three vertices lie inside it; balls
   are convex, so it then contains the whole piece, and spheres covering every piece contain
   the mesh, exactly (no sampling).
2. Candidate centres: from one source piece per grid cell, with centroid p and outward normal
   n, the medial ("shrinking ball") centre p - n t, t the radius of the largest ball tangent at
   p holding no piece centroid (computed exactly over the centroids: coarse subset, then the
   ball). Candidates are thinned to the deepest per grid cell (cells grow with the depth) and
   kept only when inside: ray parity for closed meshes, and the nearest piece seeing them on
   its inner side. Radius ``d + tolerance``, d the exact distance to the pieces (every piece
   whose centroid could be nearer is visited).
3. Greedy set cover weighted by piece area (lazy priority queue) over the interior spheres
   while each adds more than half a surface disc of radius tolerance; then, for the rest,
   surface spheres of radius ``tolerance`` at the uncovered centroids join the candidates (a
   piece fits its own: edges <= 1.5 tolerance). Spheres whose pieces other chosen spheres
   cover are dropped. Any piece still uncovered gets its own circumsphere (a guard).

The mesh orientation (outward normals) is taken from the sign of the enclosed volume. Measured
on the MBM UR5 (17 meshes, 2 mm): 12,464 spheres, about 20 s to build, cached on disk.
"""

from __future__ import annotations

import hashlib
import heapq
import logging
import math
import os
from pathlib import Path

import numba as nb
import numpy as np
from scipy.spatial import cKDTree

from planning.collision.disk_cache import SUFFIX, load_cached, save_cached

log = logging.getLogger(__name__)

VERSION = 1  # bump when the construction changes (invalidates cached covers)
# grid cells, in units of the tolerance, thinning the shrinking-ball sources, the coarse
# samples of the first depth pass and the candidate centres
SOURCE_CELL, COARSE_CELL, CANDIDATE_CELL = 1.0, 4.0, 1.0
PIECE = 1.5  # longest piece edge [tolerance]: a piece fits in a surface sphere of radius tolerance
DEEP = 4.0  # candidate cells double for every doubling of the depth beyond this [tolerance]
MIN_DEPTH = 0.25  # medial centres shallower than this [tolerance] are dropped
SHALLOW = ()  # depths [tolerance] of the extra shallow centres under each source


def split_triangles(tri: np.ndarray, limit: float) -> np.ndarray:
    """Triangles (T, 3, 3) [m] bisected at the midpoint of their longest edge until no edge is
    longer than ``limit`` [m] (longest-edge bisection keeps slivers from multiplying)."""
    done = []
    while len(tri):
        edges = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)  # edge k: v_k -> v_k+1
        long = edges.max(axis=1) > limit
        done.append(tri[~long])
        t, k = tri[long], edges[long].argmax(axis=1)
        rows = np.arange(len(t))
        a, b, c = t[rows, k], t[rows, (k + 1) % 3], t[rows, (k + 2) % 3]
        m = (a + b) / 2
        tri = np.concatenate([np.stack((a, m, c), axis=1), np.stack((m, b, c), axis=1)])
    return np.concatenate(done) if done else np.zeros((0, 3, 3))


@nb.njit(cache=True)
def _tri_distance2(px, py, pz, t):
    """Squared exact distance from a point to triangle t (3, 3) (Ericson's closest point)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        qx, qy, qz = apx - v * abx, apy - v * aby, apz - v * abz
        return qx * qx + qy * qy + qz * qz
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        qx, qy, qz = apx - w * acx, apy - w * acy, apz - w * acz
        return qx * qx + qy * qy + qz * qz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        qx = bpx - w * (t[2, 0] - t[1, 0])
        qy = bpy - w * (t[2, 1] - t[1, 1])
        qz = bpz - w * (t[2, 2] - t[1, 2])
        return qx * qx + qy * qy + qz * qz
    den = va + vb + vc
    if not den > 0.0:  # degenerate (collinear) triangle: its edges decide
        best = np.inf
        for e in range(3):
            ux, uy, uz = t[e, 0], t[e, 1], t[e, 2]
            f = (e + 1) % 3
            wx, wy, wz = t[f, 0] - ux, t[f, 1] - uy, t[f, 2] - uz
            ww = wx * wx + wy * wy + wz * wz
            s = 0.0
            if ww > 0.0:
                s = ((px - ux) * wx + (py - uy) * wy + (pz - uz) * wz) / ww
                s = min(max(s, 0.0), 1.0)
            qx, qy, qz = px - ux - s * wx, py - uy - s * wy, pz - uz - s * wz
            best = min(best, qx * qx + qy * qy + qz * qz)
        return best
    v = vb / den
    w = vc / den
    qx = apx - v * abx - w * acx
    qy = apy - v * aby - w * acy
    qz = apz - v * abz - w * acz
    return qx * qx + qy * qy + qz * qz


class _Grid:
    """Piece centroids bucketed in a uniform grid (cell ``h`` [m]) for radius searches."""

    def __init__(self, centroid: np.ndarray, h: float):
        self.lo = centroid.min(axis=0) - 1e-9
        self.h = float(h)
        key = np.floor((centroid - self.lo) / h).astype(np.int64)
        self.shape = key.max(axis=0) + 1
        flat = (key[:, 0] * self.shape[1] + key[:, 1]) * self.shape[2] + key[:, 2]
        self.order = np.argsort(flat, kind="stable").astype(np.int64)
        counts = np.bincount(flat, minlength=int(np.prod(self.shape)))
        self.start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def args(self) -> tuple:
        return self.lo, self.h, self.shape.astype(np.int64), self.start, self.order


@nb.njit(cache=True)
def _cell_range(x, r, lo, h, n):
    a = int(math.floor((x - r - lo) / h))
    b = int(math.floor((x + r - lo) / h))
    return max(a, 0), min(b, n - 1)


@nb.njit(cache=True)
def _column(cx, cy, cz, r, ix, iy, lo, h, shape):
    """z cell range of grid column (ix, iy) meeting the ball (c, r); empty when z0 > z1."""
    gx = min(max(cx, lo[0] + ix * h), lo[0] + (ix + 1) * h) - cx
    gy = min(max(cy, lo[1] + iy * h), lo[1] + (iy + 1) * h) - cy
    rest = r * r - gx * gx - gy * gy
    if rest < 0.0:
        return 1, 0
    return _cell_range(cz, math.sqrt(rest), lo[2], h, shape[2])


@nb.njit(cache=True)
def _exact_distances(points, reach, pieces, centroid, lo, h, shape, start, order):
    """Exact distance from each point to the pieces whose centroids lie within ``reach``
    (inf when there is none) and the index of the nearest such piece (-1: none)."""
    n = points.shape[0]
    dist = np.full(n, np.inf)
    near = np.full(n, -1, np.int64)
    for i in range(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        r = reach[i]
        x0, x1 = _cell_range(px, r, lo[0], h, shape[0])
        y0, y1 = _cell_range(py, r, lo[1], h, shape[1])
        best = np.inf
        arg = -1
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                z0, z1 = _column(px, py, pz, r, ix, iy, lo, h, shape)
                base = (ix * shape[1] + iy) * shape[2]
                for k in range(start[base + z0], start[base + z1 + 1]):
                    j = order[k]
                    dx = centroid[j, 0] - px
                    dy = centroid[j, 1] - py
                    dz = centroid[j, 2] - pz
                    if dx * dx + dy * dy + dz * dz > r * r:
                        continue
                    d2 = _tri_distance2(px, py, pz, pieces[j])
                    if d2 < best:
                        best = d2
                        arg = j
        dist[i] = math.sqrt(best)
        near[i] = arg
    return dist, near


@nb.njit(cache=True)
def _covered_pieces(centres, radii, pieces, lo, h, shape, start, order, fill, indptr, out):
    """Pieces with all three vertices inside sphere i: counts per sphere (fill=False) or the
    indices written to out[indptr[i]:indptr[i+1]] (fill=True). A piece's vertices are within
    its circumradius of its centroid, so only centroids within the radius are visited."""
    n = centres.shape[0]
    counts = np.zeros(n, np.int64)
    for i in range(n):
        cx, cy, cz = centres[i, 0], centres[i, 1], centres[i, 2]
        r = radii[i]
        r2 = r * r
        x0, x1 = _cell_range(cx, r, lo[0], h, shape[0])
        y0, y1 = _cell_range(cy, r, lo[1], h, shape[1])
        m = 0
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                z0, z1 = _column(cx, cy, cz, r, ix, iy, lo, h, shape)
                base = (ix * shape[1] + iy) * shape[2]
                for k in range(start[base + z0], start[base + z1 + 1]):
                    j = order[k]
                    inside = True
                    for v in range(3):
                        dx = pieces[j, v, 0] - cx
                        dy = pieces[j, v, 1] - cy
                        dz = pieces[j, v, 2] - cz
                        if dx * dx + dy * dy + dz * dz > r2:
                            inside = False
                            break
                    if inside:
                        if fill:
                            out[indptr[i] + m] = j
                        m += 1
        counts[i] = m
    return counts


@nb.njit(cache=True)
def _parity_z(points, tri, start, order, lo, h, nx, ny):
    """Crossings of the +z ray from each point with the triangles (mod 2), the triangles
    bucketed by the grid cells (edge h) their xy bounding boxes touch."""
    out = np.zeros(points.shape[0], np.bool_)
    for i in range(points.shape[0]):
        px = points[i, 0] + 1.2345e-10  # off any shared edge or vertex in practice
        py = points[i, 1] + 2.3456e-10
        pz = points[i, 2]
        ix = int(math.floor((px - lo[0]) / h))
        iy = int(math.floor((py - lo[1]) / h))
        if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
            continue
        cell = ix * ny + iy
        odd = False
        for k in range(start[cell], start[cell + 1]):
            t = tri[order[k]]
            w0 = (t[1, 0] - px) * (t[2, 1] - py) - (t[2, 0] - px) * (t[1, 1] - py)
            w1 = (t[2, 0] - px) * (t[0, 1] - py) - (t[0, 0] - px) * (t[2, 1] - py)
            w2 = (t[0, 0] - px) * (t[1, 1] - py) - (t[1, 0] - px) * (t[0, 1] - py)
            if not ((w0 > 0 and w1 > 0 and w2 > 0) or (w0 < 0 and w1 < 0 and w2 < 0)):
                continue
            z = (w0 * t[0, 2] + w1 * t[1, 2] + w2 * t[2, 2]) / (w0 + w1 + w2)
            if z > pz:
                odd = not odd
        out[i] = odd
    return out


def inside_mesh(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(N,) True where a point is inside a closed mesh ``tri`` (T, 3, 3) by ray parity (+z);
    meaningless for open meshes (only the covers' tightness relies on it)."""
    points = np.ascontiguousarray(points, np.float64)
    tri = np.ascontiguousarray(tri, np.float64)
    lo = tri[:, :, :2].min(axis=(0, 1)) - 1e-9
    span = tri[:, :, :2].max(axis=(0, 1)) - lo + 1e-9
    h = float(max(np.sqrt(span[0] * span[1] / max(len(tri), 1)) * 2, 1e-6))
    nx, ny = int(span[0] // h) + 1, int(span[1] // h) + 1
    a = np.floor((tri[:, :, :2].min(axis=1) - lo) / h).astype(np.int64)
    b = np.floor((tri[:, :, :2].max(axis=1) - lo) / h).astype(np.int64)
    owner, cells = [], []
    for dx in range(int((b - a)[:, 0].max()) + 1):
        for dy in range(int((b - a)[:, 1].max()) + 1):
            ok = (a[:, 0] + dx <= b[:, 0]) & (a[:, 1] + dy <= b[:, 1])
            owner.append(np.flatnonzero(ok))
            cells.append((a[ok, 0] + dx) * ny + a[ok, 1] + dy)
    owner, cells = np.concatenate(owner), np.concatenate(cells)
    order = owner[np.argsort(cells, kind="stable")].astype(np.int64)
    start = np.concatenate([[0], np.cumsum(np.bincount(cells, minlength=nx * ny))])
    return _parity_z(points, tri, start.astype(np.int64), order, lo, h, nx, ny)


def point_mesh_distance(
    points: np.ndarray, pieces: np.ndarray, centroid: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(exact distance [m] to the union of triangles ``pieces`` (P, 3, 3), index of the
    nearest piece) for points (N, 3).

    The nearest centroid is at some distance e >= the exact distance d; the piece at distance
    d has its centroid within d + rho <= e + rho (rho: the largest centroid-to-vertex
    distance), so only pieces with centroids within e + rho are visited.
    """
    points = np.ascontiguousarray(points, np.float64)
    pieces = np.ascontiguousarray(pieces, np.float64)
    if centroid is None:
        centroid = pieces.mean(axis=1)
    rho = float(np.linalg.norm(pieces - centroid[:, None], axis=2).max())
    e, _ = cKDTree(centroid).query(points)
    grid = _Grid(centroid, max(2 * rho, 1e-6))
    reach = e + rho * (1 + 1e-9) + 1e-12
    return _exact_distances(points, reach, pieces, centroid, *grid.args())


def _coverage(
    centres: np.ndarray, radii: np.ndarray, grid: _Grid, pieces: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """CSR (indptr, indices): the pieces whose three vertices lie inside each sphere."""
    empty = np.zeros(0, np.int64)
    counts = _covered_pieces(centres, radii, pieces, *grid.args(), False, empty, empty)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    out = np.empty(int(indptr[-1]), np.int64)
    _covered_pieces(centres, radii, pieces, *grid.args(), True, indptr, out)
    return indptr, out


@nb.njit(cache=True)
def _tangent_radius(px, py, pz, nx, ny, nz, qx, qy, qz):
    """Radius of the ball tangent at p (outward normal n, centre p - n t) through q; inf when
    q is not on the inner side of p's tangent plane."""
    dx, dy, dz = px - qx, py - qy, pz - qz
    den = 2.0 * (nx * dx + ny * dy + nz * dz)
    if den <= 1e-15:
        return np.inf
    return (dx * dx + dy * dy + dz * dz) / den


@nb.njit(cache=True)
def _medial_depths_all(p, n, samples, start):
    """Largest t <= start per point such that the ball tangent at p (centre p - n t) holds no
    sample strictly inside: the minimum tangent radius over all samples (brute force)."""
    out = start.copy()
    for i in range(p.shape[0]):
        best = out[i]
        for j in range(samples.shape[0]):
            f = _tangent_radius(
                p[i, 0], p[i, 1], p[i, 2], n[i, 0], n[i, 1], n[i, 2],
                samples[j, 0], samples[j, 1], samples[j, 2],
            )  # fmt: skip
            if f < best:
                best = f
        out[i] = best
    return out


@nb.njit(cache=True)
def _medial_depths(p, n, start, samples, lo, h, shape, first, order):
    """As :func:`_medial_depths_all` with the samples in a grid: a sample with tangent radius
    below start[i] lies inside the ball of radius start[i], so only that ball is searched."""
    out = start.copy()
    for i in range(p.shape[0]):
        t = start[i]
        cx, cy, cz = p[i, 0] - n[i, 0] * t, p[i, 1] - n[i, 1] * t, p[i, 2] - n[i, 2] * t
        x0, x1 = _cell_range(cx, t, lo[0], h, shape[0])
        y0, y1 = _cell_range(cy, t, lo[1], h, shape[1])
        best = t
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                z0, z1 = _column(cx, cy, cz, t, ix, iy, lo, h, shape)
                base = (ix * shape[1] + iy) * shape[2]
                for k in range(first[base + z0], first[base + z1 + 1]):
                    j = order[k]
                    f = _tangent_radius(
                        p[i, 0], p[i, 1], p[i, 2], n[i, 0], n[i, 1], n[i, 2],
                        samples[j, 0], samples[j, 1], samples[j, 2],
                    )  # fmt: skip
                    if f < best:
                        best = f
        out[i] = best
    return out


def _greedy(
    indptr: np.ndarray,
    indices: np.ndarray,
    weight: np.ndarray,
    covered: np.ndarray,
    min_gain: float = 0.0,
) -> np.ndarray:
    """Greedy weighted set cover with a lazy priority queue: takes the set adding the most
    uncovered weight while that gain exceeds ``min_gain``; marks ``covered`` in place and
    returns the chosen set indices."""
    sizes = np.diff(indptr)
    fresh_w = np.where(covered, 0.0, weight)
    gain = np.add.reduceat(np.append(fresh_w[indices], 0.0), indptr[:-1]) * (sizes > 0)
    heap = [(-g, s) for s, g in enumerate(gain) if g > min_gain]
    heapq.heapify(heap)
    chosen = []
    while heap:
        _, s = heapq.heappop(heap)
        members = indices[indptr[s] : indptr[s + 1]]
        fresh = members[~covered[members]]
        g = float(weight[fresh].sum())
        if g <= min_gain or not len(fresh):
            continue
        if heap and g < -heap[0][0] * (1 - 1e-12):
            heapq.heappush(heap, (-g, s))
            continue
        covered[fresh] = True
        chosen.append(s)
    return np.array(chosen, np.int64)


def _drop_redundant(
    chosen: np.ndarray, indptr: np.ndarray, indices: np.ndarray, n: int
) -> np.ndarray:
    """Chosen sets minus those (smallest first) whose every piece another kept set covers."""
    count = np.zeros(n, np.int64)
    for s in chosen:
        count[indices[indptr[s] : indptr[s + 1]]] += 1
    keep = np.ones(len(chosen), bool)
    for k in np.argsort(np.diff(indptr)[chosen], kind="stable"):
        members = indices[indptr[chosen[k]] : indptr[chosen[k] + 1]]
        if (count[members] >= 2).all():
            count[members] -= 1
            keep[k] = False
    return chosen[keep]


def medial_cover(vertices: np.ndarray, triangles: np.ndarray, tolerance: float) -> np.ndarray:
    """Spheres (S, 4) [m] whose union contains every triangle; interior centres are chosen so
    that each sphere pokes out of the body by at most ``tolerance`` [m] (see module doc)."""
    V = np.asarray(vertices, float)
    T = np.asarray(triangles, np.int64)
    tri = V[T]
    volume = np.einsum("nd,nd->n", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    orient = 1.0 if volume >= 0 else -1.0
    closed = _is_closed(T)
    pieces = np.ascontiguousarray(split_triangles(tri, PIECE * tolerance))
    centroid = pieces.mean(axis=1)
    normal = orient * np.cross(pieces[:, 1] - pieces[:, 0], pieces[:, 2] - pieces[:, 0])
    area2 = np.linalg.norm(normal, axis=1)
    weight = area2 / 2 + 1e-15
    normal = normal / np.maximum(area2, 1e-300)[:, None]
    rho = float(np.linalg.norm(pieces - centroid[:, None], axis=2).max())
    extent = float(np.linalg.norm(np.ptp(V, axis=0)))
    grid = _Grid(centroid, max(2 * rho, tolerance))
    # medial-axis centres from one source piece (with a usable normal) per grid cell
    good = np.flatnonzero(area2 > 1e-14)
    good = good[_one_per_cell(centroid[good], SOURCE_CELL * tolerance)]
    p, n = centroid[good], normal[good]
    # depths against every centroid: exact against a coarse subset first (an upper bound),
    # then against the centroids within that ball
    coarse = _one_per_cell(centroid, COARSE_CELL * tolerance)
    start = _medial_depths_all(p, n, centroid[coarse], np.full(len(good), extent))
    depth = _medial_depths(p, n, start, centroid, *grid.args())
    # medial centres, and shallow ones a few tolerances under each source
    keep = depth > MIN_DEPTH * tolerance
    centre = [p[keep] - n[keep] * depth[keep, None]]
    for k in SHALLOW:
        shallow = keep & (depth > 2 * k * tolerance)
        centre.append(p[shallow] - n[shallow] * (k * tolerance))
    depth = np.concatenate([depth[keep]] + [np.full(len(c), 0.0) for c in centre[1:]])
    centre = np.concatenate(centre)
    # thin: one (the deepest) per grid cell, cells growing with the depth (deep spheres are
    # large and many nearby centres cover nearly the same pieces)
    level = np.floor(np.log2(np.maximum(depth / (DEEP * tolerance), 1.0)))
    cell = CANDIDATE_CELL * tolerance * 2.0**level
    pick = _one_per_cell(np.column_stack([centre / cell[:, None], level]), 1.0, -depth)
    centre = np.ascontiguousarray(centre[pick])
    e, _ = cKDTree(centroid).query(centre)
    d, near = _exact_distances(centre, e + rho * (1 + 1e-9) + 1e-12, pieces, centroid, *grid.args())
    # keep candidates inside the mesh (ray parity; their nearest piece sees them on its inner
    # side when the mesh is open)
    inner = (near >= 0) & (np.einsum("nd,nd->n", centre - centroid[near], normal[near]) < 0)
    if closed:
        inner &= inside_mesh(centre, tri)
    centre, radius = centre[inner], d[inner] + tolerance
    covered = np.zeros(len(pieces), bool)
    # phase 1: interior spheres while each adds more than a surface sphere could
    indptr, indices = _coverage(centre, radius, grid, pieces)
    chosen = [_greedy(indptr, indices, weight, covered, min_gain=np.pi * tolerance**2 / 2)]
    # phase 2: the rest, with surface spheres of radius ``tolerance`` at uncovered centroids
    rest = np.flatnonzero(~covered)
    if len(rest):
        extra = np.ascontiguousarray(centroid[rest])
        ip2, ind2 = _coverage(extra, np.full(len(rest), tolerance), grid, pieces)
        indptr = np.concatenate([indptr, indptr[-1] + ip2[1:]])
        indices = np.concatenate([indices, ind2])
        centre = np.concatenate([centre, extra])
        radius = np.concatenate([radius, np.full(len(rest), tolerance)])
        chosen.append(_greedy(indptr, indices, weight, covered))
    chosen = _drop_redundant(np.concatenate(chosen), indptr, indices, len(pieces))
    spheres = [np.column_stack([centre[chosen], radius[chosen]])]
    if not covered.all():  # guard: a piece's own circumsphere about its centroid
        rest = ~covered
        r = np.linalg.norm(pieces[rest] - centroid[rest, None], axis=2).max(axis=1)
        spheres.append(np.column_stack([centroid[rest], r]))
        log.info("mesh cover: %d pieces got their own sphere", int(rest.sum()))
    out = np.concatenate(spheres)
    out[:, 3] = out[:, 3] * (1 + 1e-9) + 1e-9
    return out


def _is_closed(T: np.ndarray) -> bool:
    """At least 99 % of the edges shared by exactly two triangles (by vertex index): closed
    enough for ray parity to tell inside from outside almost everywhere."""
    e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool((counts == 2).mean() >= 0.99)


def _one_per_cell(points: np.ndarray, cell: float, rank: np.ndarray | None = None) -> np.ndarray:
    """Indices of one point per grid cell of edge ``cell`` (the lowest ``rank`` if given)."""
    key = np.floor(points / cell).astype(np.int64)
    rank = np.zeros(len(points)) if rank is None else rank
    order = np.lexsort((rank, *key.T[::-1]))
    key = key[order]
    first = np.ones(len(order), bool)
    first[1:] = (key[1:] != key[:-1]).any(axis=1)
    return np.sort(order[first])


def disk_cache_dir(kind: str = "mesh-covers") -> Path | None:
    """The folder for cached ``kind`` files: ``$HARVEST_ARM_CACHE/kind`` (empty: no disk
    cache, None), else ``$XDG_CACHE_HOME/harvest-arm/kind`` or ``~/.cache/harvest-arm/kind``."""
    root = os.environ.get("HARVEST_ARM_CACHE")
    if root == "":
        return None
    if not root:
        root = str(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "harvest-arm")
    return Path(root) / kind


def cached_medial_cover(
    vertices: np.ndarray, triangles: np.ndarray, tolerance: float
) -> np.ndarray:
    """:func:`medial_cover`, stored on disk (``~/.cache/harvest-arm/mesh-covers``, see
    :func:`disk_cache_dir`) keyed by the mesh data, the tolerance and this module's source, so an
    edited construction never reuses old covers (``HARVEST_ARM_CACHE=""`` disables it)."""
    V = np.ascontiguousarray(vertices, np.float64)
    T = np.ascontiguousarray(triangles, np.int64)
    folder = disk_cache_dir()
    if folder is None:
        return medial_cover(V, T, tolerance)
    h = hashlib.sha256()
    h.update(Path(__file__).read_bytes())  # the construction itself
    h.update(f"v{VERSION} tol={tolerance!r} {V.shape} {T.shape}".encode())
    h.update(V.tobytes())
    h.update(T.tobytes())
    key = h.hexdigest()[:32]
    path = folder / f"{key}{SUFFIX}"
    spheres = load_cached(path, "mesh cover", key)
    if spheres is not None and spheres.ndim == 2 and spheres.shape[1] == 4:
        return spheres
    spheres = medial_cover(V, T, tolerance)
    save_cached(path, spheres, "mesh cover", key)
    return spheres
