"""Collision boxes that match an object's shape: fitted to its convex parts, volume error bounded.

The "boxes" representation collides with oriented boxes. One minimum-volume box around each
convex part (`record.fit_box`) bounds the part, so every curved part grows: a cylinder's box
holds 4/pi = 1.27x its volume, a sphere's 6/pi = 1.91x. `fit_boxes` instead fits the boxes to
the parts' union R (the solid the "hulls" representation collides with) and measures:

  error: vol(B xor R) / vol(R), the share of the object's volume that collision gets wrong
    (added or missing), B the union of the boxes. Estimated on sample points (a scrambled
    Sobol sequence): the fit's own, then, for the figure returned, 4x as many fresh ones.

Fit: each box starts as its part's minimum-volume box; then each of its six faces moves, in
turn, to the position on a grid across the box that minimises the error of the whole union
(coordinate descent, a few sweeps). While the error exceeds the bound and fewer than
`max_boxes` boxes are used, the move that lowers it most is made: either split a part in two
across its longest axis (a box for each half), or add a second box around a part turned 45 deg
about one of its axes (a square and a turned square make an octagon: a cylinder's error goes
from 18 % to 10 %). What the fit reaches is returned, met or not; the caller reports it. Measured (fresh points):
a sphere 19 % with 6 boxes, a torus 28 % with 8 (own points): curved objects can miss the bound, and
those are the ones to collect with the "hulls" representation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from mjx_preafford.objects.record import MIN_BOX_HALF

BOUND = 0.15  # the target error per object (issue 39: <= 15 %)
MAX_BOXES = 8  # the largest box signature (scene.SIGNATURES)
_STEPS = 13  # candidate positions per face and sweep
_SWEEPS = 3


@dataclasses.dataclass(frozen=True)
class BoxFit:
    """boxes: (K, 10) centre (m), quaternion wxyz, half extents (m), object frame.
    error: vol(boxes xor parts) / vol(parts); volume_ratio: vol(boxes) / vol(parts);
    bounding_error: the error of one minimum-volume bounding box per part (the former fit);
    met: error <= the bound asked for."""

    boxes: np.ndarray
    error: float
    volume_ratio: float
    bounding_error: float
    met: bool

    def summary(self) -> str:
        """One line: boxes, error, volume ratio, and what the bounding boxes gave."""
        return (f"{len(self.boxes)} boxes, volume error {100 * self.error:.1f} % "
                f"(boxes hold {self.volume_ratio:.2f}x the volume; one bounding box per part: "
                f"{100 * self.bounding_error:.1f} %)")


@dataclasses.dataclass
class _Box:
    rot: np.ndarray  # (3, 3) columns = box axes in the object frame
    origin: np.ndarray  # (3,) a point of the object frame; the box spans origin + rot @ [lo, hi]
    lo: np.ndarray  # (3,)
    hi: np.ndarray  # (3,)
    limit_lo: np.ndarray  # (3,) how far its faces may move (the part's extent in this frame)
    limit_hi: np.ndarray

    def row(self) -> np.ndarray:
        rot = self.rot
        centre = self.origin + rot @ (0.5 * (self.lo + self.hi))
        m = np.eye(4)
        m[:3, :3] = rot
        quat = trimesh.transformations.quaternion_from_matrix(m)
        half = np.maximum(0.5 * (self.hi - self.lo), MIN_BOX_HALF)
        return np.concatenate([centre, quat, half])


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, np.float64)
    return pts[ConvexHull(pts).vertices]


def _box_around(points: np.ndarray, rot: np.ndarray | None = None) -> _Box:
    """The box of `points` (P, 3): minimum-volume (rot None) or along the axes `rot` (3, 3)."""
    points = _hull_vertices(points)
    if rot is None:
        to_origin, _ = trimesh.bounds.oriented_bounds(points)
        rot = np.linalg.inv(to_origin)[:3, :3].copy()
        if np.linalg.det(rot) < 0:  # a proper rotation, so that it has a quaternion
            rot[:, 2] *= -1.0
    local = points @ rot
    lo, hi = local.min(axis=0), local.max(axis=0)
    return _Box(rot, np.zeros(3), lo.copy(), hi.copy(), lo.copy(), hi.copy())


def _inside_hulls(hulls: list[np.ndarray], pts: np.ndarray) -> np.ndarray:
    """(N,) bool: points inside any of the convex parts."""
    out = np.zeros(len(pts), bool)
    for h in hulls:
        eq = ConvexHull(h).equations
        out |= (pts @ eq[:, :3].T + eq[:, 3] <= 1e-9).all(axis=1)
    return out


def _domain(hulls: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (3,) of a box that holds every candidate box: each part's minimum-volume box,
    grown to hold its 45-deg turns (up to sqrt(2) x its half extents from its centre)."""
    corners = []
    for h in hulls:
        b = _box_around(h)
        mid, half = 0.5 * (b.lo + b.hi), 0.5 * (b.hi - b.lo)
        r = np.sqrt(2.0) * half
        c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * r + mid
        corners.append(c @ b.rot.T)
    corners = np.concatenate(corners)
    return corners.min(axis=0), corners.max(axis=0)


def _sobol(n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    return qmc.Sobol(3, scramble=True, seed=seed).random(n)


def _inside_samples(hulls: list[np.ndarray], n: int, seed: int) -> np.ndarray:
    """(n, 3) points uniform in the union of the parts (rejection in the parts' bounding box)."""
    lo = np.concatenate(hulls).min(axis=0)
    hi = np.concatenate(hulls).max(axis=0)
    out, s = [], seed
    while sum(len(x) for x in out) < n:
        u = lo + (hi - lo) * _sobol(8192, s)
        out.append(u[_inside_hulls(hulls, u)])
        s += 1
        if s - seed > 64:
            raise ValueError("the parts fill less than 1/5000 of their bounding box")
    return np.concatenate(out)[:n]


class _Fit:
    """Sample points and their weights; the boxes' error is a weighted count of wrong points.

    Two sets, so that a thin object gets as many points inside it as a round one: points
    uniform in the parts (weight vol(R) / n each: they measure the volume boxes miss) and
    points uniform in the domain, kept where outside the parts (weight vol(D) / n: they
    measure the volume boxes add). vol(R) itself: the parts' share of the domain points.
    """

    def __init__(self, hulls: list[np.ndarray], samples: int, seed: int):
        lo, hi = _domain(hulls)
        dom = lo + (hi - lo) * _sobol(samples, seed)
        in_dom = _inside_hulls(hulls, dom)
        vol_d = float(np.prod(hi - lo))
        if in_dom.sum() < 8:
            raise ValueError(f"the parts fill only {int(in_dom.sum())} of {samples} sample points")
        self.volume = vol_d * in_dom.mean()  # m^3
        inner = _inside_samples(hulls, samples // 2, seed + 1)
        self.pts = np.concatenate([inner, dom[~in_dom]])
        self.ref = np.concatenate([np.ones(len(inner), bool), np.zeros(int((~in_dom).sum()), bool)])
        # Weights relative to vol(R): an error of 1 is the object's whole volume.
        self.w = np.where(self.ref, 1.0 / len(inner), vol_d / samples / self.volume)

    def local(self, b: _Box) -> np.ndarray:
        return (self.pts - b.origin) @ b.rot

    def inside(self, b: _Box, local: np.ndarray | None = None) -> np.ndarray:
        loc = self.local(b) if local is None else local
        return ((loc >= b.lo) & (loc <= b.hi)).all(axis=1)

    def cover(self, boxes: list[_Box]) -> np.ndarray:
        out = np.zeros(len(self.pts), bool)
        for b in boxes:
            out |= self.inside(b)
        return out

    def error(self, boxes: list[_Box]) -> float:
        return float(self.w[self.cover(boxes) ^ self.ref].sum())

    def box_volume(self, boxes: list[_Box]) -> float:
        """vol(union of boxes) / vol(R)."""
        c = self.cover(boxes)
        return float(self.w[c].sum())

    def optimise(self, boxes: list[_Box], which: list[int], sweeps: int = _SWEEPS) -> None:
        """Coordinate descent over the faces of boxes[which] (in place)."""
        masks = [self.inside(b) for b in boxes]
        for _ in range(sweeps):
            for j in which:
                others = np.zeros(len(self.pts), bool)
                for i, m in enumerate(masks):
                    if i != j:
                        others |= m
                b = boxes[j]
                loc = self.local(b)
                for axis in range(3):
                    for side in (0, 1):
                        rest = np.ones(len(self.pts), bool)
                        for a in range(3):
                            if a != axis:
                                rest &= (loc[:, a] >= b.lo[a]) & (loc[:, a] <= b.hi[a])
                        lo_lim, hi_lim = b.limit_lo[axis], b.limit_hi[axis]
                        gap = 2 * MIN_BOX_HALF
                        if side == 0:
                            cand = np.linspace(lo_lim, b.hi[axis] - gap, _STEPS)
                            ins = rest & (loc[:, axis][None] >= cand[:, None]) & (loc[:, axis] <= b.hi[axis])
                        else:
                            cand = np.linspace(b.lo[axis] + gap, hi_lim, _STEPS)
                            ins = rest & (loc[:, axis][None] <= cand[:, None]) & (loc[:, axis] >= b.lo[axis])
                        err = ((ins | others) ^ self.ref) @ self.w
                        best = cand[int(np.argmin(err))]
                        if side == 0:
                            b.lo[axis] = best
                        else:
                            b.hi[axis] = best
                masks[j] = self.inside(b)


def _turned(rot: np.ndarray, axis: int) -> np.ndarray:
    """rot (3, 3) turned 45 deg about its own column `axis`."""
    c = s = np.sqrt(0.5)
    i, j = [a for a in range(3) if a != axis]
    out = rot.copy()
    out[:, i], out[:, j] = c * rot[:, i] + s * rot[:, j], -s * rot[:, i] + c * rot[:, j]
    return out


def _clip(points: np.ndarray, origin: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """The convex piece (vertices (P, 3)) on the side of the plane that `normal` points to, as
    hull vertices; None where nothing solid is left."""
    hull = ConvexHull(points)
    pts = hull.points[hull.vertices]
    d = (hull.points - origin) @ normal
    if (d[hull.vertices] >= 0).all():
        return pts
    if (d[hull.vertices] <= 0).all():
        return None
    # The clipped polytope's vertices: the kept vertices and where the hull's edges cross the plane.
    tri = hull.simplices
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1), axis=0)
    i, j = edges[:, 0], edges[:, 1]
    crossing = (d[i] > 0) != (d[j] > 0)
    i, j = i[crossing], j[crossing]
    t = d[i] / (d[i] - d[j])
    half = np.concatenate([pts[d[hull.vertices] >= 0], hull.points[i] + t[:, None] * (hull.points[j] - hull.points[i])])
    if len(half) < 4 or np.linalg.matrix_rank(half - half.mean(axis=0), tol=1e-7) < 3:
        return None
    try:
        return _hull_vertices(half)
    except Exception:  # scipy's QhullError: a sliver too thin to hold a solid
        return None


def _halves(pieces: list[np.ndarray], axis: int) -> list[list[np.ndarray]] | None:
    """A part (convex pieces) cut in two across its box's `axis` through the box's centre:
    the two parts' pieces, or None where a side holds nothing."""
    b = _box_around(np.concatenate(pieces))
    normal = b.rot[:, axis]
    origin = b.rot @ (0.5 * (b.lo + b.hi))
    out = []
    for n in (normal, -normal):
        side = [c for c in (_clip(p, origin, n) for p in pieces) if c is not None]
        if not side:
            return None
        out.append(side)
    return out


def _moves(fit: _Fit, boxes: list[_Box], parts: list[list[np.ndarray]], j: int):
    """Candidate refinements of box j: (boxes, parts, the boxes to optimise)."""
    pts = np.concatenate(parts[j])
    for axis in range(3):
        halves = _halves(parts[j], axis)
        if halves is not None:
            new = [_box_around(np.concatenate(h), boxes[j].rot) for h in halves]
            yield boxes[:j] + new + boxes[j + 1:], parts[:j] + halves + parts[j + 1:], [j, j + 1]
        turned = _box_around(pts, _turned(boxes[j].rot, axis))
        fit.optimise([turned], [0], sweeps=2)  # alone first: two full boxes would lock each other
        yield boxes + [turned], parts + [parts[j]], [j, len(boxes)]


def _copy(boxes: list[_Box]) -> list[_Box]:
    return [dataclasses.replace(b, lo=b.lo.copy(), hi=b.hi.copy()) for b in boxes]


def _refine(fit: _Fit, boxes: list[_Box], parts: list[list[np.ndarray]], bound: float, max_boxes: int):
    """Greedy: the best move on the boxes with the most misfit, while it helps. -> (boxes, error)."""
    fit.optimise(boxes, list(range(len(boxes))))
    err = fit.error(boxes)
    while err > bound and len(boxes) < max_boxes:
        wrong = fit.cover(boxes) ^ fit.ref
        # A box's share of the misfit: wrong points within its part's extent.
        blame = [((fit.local(b) >= b.limit_lo) & (fit.local(b) <= b.limit_hi)).all(axis=1)[wrong].sum() for b in boxes]
        best = None
        for j in np.argsort(blame)[::-1][:2]:
            for cand, cand_parts, which in _moves(fit, _copy(boxes), parts, int(j)):
                cand = _copy(cand)
                fit.optimise(cand, which, sweeps=2)
                e = fit.error(cand)
                if best is None or e < best[0]:
                    best = (e, cand, cand_parts)
        if best is None or best[0] >= err - 1e-4:  # no move helps any more
            break
        _, boxes, parts = best
        fit.optimise(boxes, list(range(len(boxes))), sweeps=1)
        err = fit.error(boxes)
    return boxes, err


def fit_boxes(hulls: list[np.ndarray], *, bound: float = BOUND, max_boxes: int = MAX_BOXES, samples: int = 8192,
              seed: int = 0) -> BoxFit:
    """Boxes matched to the union of convex parts `hulls` (each (Vi, 3), m, object frame).

    One box per part, refined; where that misses the bound, also one box around everything,
    refined (a plate's 8 pie slices may be better as 2 boxes than as 8), the better kept. No more
    than max(max_boxes, parts) boxes. Deterministic for the same parts and seed.
    """
    hulls = [np.asarray(h, np.float64) for h in hulls]
    fit = _Fit(hulls, samples, seed)
    bounding = [_box_around(h) for h in hulls]
    results = [_refine(fit, _copy(bounding), [[h] for h in hulls], bound, max(max_boxes, len(hulls)))]
    if len(hulls) > 1 and results[0][1] > bound:
        whole = _box_around(np.concatenate(hulls))
        results.append(_refine(fit, [whole], [hulls], bound, max_boxes))
    boxes, _ = min(results, key=lambda r: (max(r[1], bound), len(r[0])))
    # The faces were chosen on these points, so their error is optimistic (a sphere: 14.8 % on
    # them, 18 % measured apart): the figures returned come from 4x as many fresh points.
    check = _Fit(hulls, 4 * samples, seed + 1000)
    err = check.error(boxes)
    rows = np.stack([b.row() for b in boxes])
    ratio = check.box_volume(boxes)  # the union's volume: overlaps counted once
    return BoxFit(boxes=rows, error=err, volume_ratio=ratio, bounding_error=check.error(bounding),
                  met=err <= bound)
