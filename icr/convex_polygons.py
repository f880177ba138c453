"""Convex planar polygons, many at once: clipping by half-spaces and distances to segments.

The proofs of :mod:`icr.contact_proof` and the generators of
:func:`icr.fingertip_field.feature_generator_table` clip each face of a surface of fingertip
centres by the half-spaces where one object feature can be the nearest (its prism, slab and
wedge, or cone), hundreds of thousands of (face, feature) pairs at a time, each with its own
planes. No library at hand does that vectorised (trimesh slices every face by one plane;
shapely clips one polygon per call), so this module does, in numpy: each polygon is an
``(m, 3)`` array of corners in order, ``count`` of them real.
"""

from __future__ import annotations

import numpy as np

from .arrays import cross

SLACK = 1e-9
"""Slack of every comparison, as a fraction of the object's size: a feature on the edge of a
test is kept (rounding is about 1e-16 of the size)."""


def clip(poly, count, normal, offset):
    """Convex planar polygons ``(p, m, 3)`` with ``count`` corners each, clipped to the
    half-spaces ``normal . x + offset >= 0``: the clipped polygons (as wide as the most
    corners) and their counts."""
    p, m = poly.shape[:2]
    rows = np.arange(p)[:, None]
    idx = np.arange(m)[None]
    valid = idx < count[:, None]
    nxt = np.where(idx + 1 < count[:, None], idx + 1, 0)
    s = np.einsum("pmd,pd->pm", poly, normal) + offset[:, None]
    s_next = s[rows, nxt]
    p_next = poly[rows, nxt]
    ahead = s >= 0
    inside = valid & ahead
    crossing = valid & (ahead != (s_next >= 0))
    w = np.where(crossing, s / np.where(crossing, s - s_next, 1.0), 0.0)
    both = np.stack([poly, poly + w[:, :, None] * (p_next - poly)], axis=2).reshape(p, 2 * m, 3)
    emit = np.stack([inside, crossing], axis=2).reshape(p, 2 * m)
    new_count = emit.sum(axis=1)
    out = np.zeros((p, max(int(new_count.max()) if p else 0, 1), 3))
    r, c = np.nonzero(emit)
    out[r, (np.cumsum(emit, axis=1) - 1)[r, c]] = both[r, c]
    return out, new_count


_EMPTY_MARGIN = 1e-12
"""How far outside a half-space, relative to the size of the terms compared, a triangle's
corners must all lie for :func:`clipped` to drop it before clipping (rounding is about 1e-16
of them)."""


def clipped(tri, planes):
    """Each triangle clipped by its half-spaces ``(normal (p, 3), offset (p,))`` in turn, the
    emptied ones dropped as they empty: ``(polygons, counts, indices of the non-empty)``.
    Triangles inside all their half-spaces (most faces of a surface of centres lie inside the
    prism of the object face they touch) are kept whole without clipping, and those with every
    corner outside one of them (most candidate features of the proof) dropped at once."""
    tri = np.asarray(tri, dtype=float)
    whole = np.ones(len(tri), dtype=bool)
    # every corner outside one half-space by more than rounding: no corner that clipping by
    # the planes before it interpolates can come out inside it, so clip() would empty it
    empty = np.zeros(len(tri), dtype=bool)
    size = np.abs(tri).max(axis=(1, 2))
    for normal, offset in planes:
        height = np.einsum("pkd,pd->pk", tri, normal)
        whole &= (height >= -offset[:, None]).all(axis=1)
        scale = np.abs(normal).sum(axis=1) * size + np.abs(offset)
        empty |= (height + offset[:, None] < -_EMPTY_MARGIN * scale[:, None]).all(axis=1)
    alive = np.flatnonzero(~whole & ~empty)
    poly = tri[alive]
    count = np.full(len(alive), 3, dtype=np.int64)
    for normal, offset in planes:
        if alive.size == 0:
            break
        poly, count = clip(poly, count, normal[alive], offset[alive])
        keep = count > 0
        if not keep.all():
            alive, poly, count = alive[keep], poly[keep], count[keep]
    kept = np.flatnonzero(whole)
    width = max(3, poly.shape[1])
    out = np.zeros((len(kept) + len(alive), width, 3))
    out[: len(kept), :3] = tri[kept]
    out[len(kept) :, : poly.shape[1]] = poly
    counts = np.concatenate([np.full(len(kept), 3, dtype=np.int64), count])
    return out, counts, np.concatenate([kept, alive])


def segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Distance between segments ``p1 q1`` and ``p2 q2`` (either may be a point), broadcast."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...d,...d->...", d1, d1)
    e = np.einsum("...d,...d->...", d2, d2)
    f = np.einsum("...d,...d->...", d2, r)
    c = np.einsum("...d,...d->...", d1, r)
    b = np.einsum("...d,...d->...", d1, d2)
    tiny = 1e-300
    denom = a * e - b * b
    general = denom > 1e-12 * np.maximum(a * e, tiny)
    s = np.clip(np.where(general, (b * f - c * e) / np.maximum(denom, tiny), 0.0), 0.0, 1.0)
    t = (b * s + f) / np.maximum(e, tiny)
    low, high = t < 0, t > 1
    t = np.clip(t, 0.0, 1.0)
    s = np.where(low, np.clip(-c / np.maximum(a, tiny), 0, 1), s)
    s = np.where(high, np.clip((b - c) / np.maximum(a, tiny), 0, 1), s)
    # the second a point: the first's nearest point to it; the first a point: s = 0
    point2 = e <= tiny
    t = np.where(point2, 0.0, t)
    s = np.where(point2, np.clip(-c / np.maximum(a, tiny), 0, 1), s)
    s = np.where(a > tiny, s, 0.0)
    t = np.where((a <= tiny) & ~point2, np.clip(f / np.maximum(e, tiny), 0, 1), t)
    gap = p1 + s[..., None] * d1 - p2 - t[..., None] * d2
    best = np.linalg.norm(gap, axis=-1)
    # and each end against the other segment: every candidate is a distance between points of
    # the two, so the least is never below the true one, and for (nearly) parallel segments,
    # whose interior formula cancels, the true one is at an end (a 20 mm side and a 5 mm edge
    # 5e-7 rad apart: the formula alone was 2.5e-9 m over)
    for point, start, along, length in (
        (p1, p2, d2, e),
        (q1, p2, d2, e),
        (p2, p1, d1, a),
        (q2, p1, d1, a),
    ):
        w = np.clip(
            np.einsum("...d,...d->...", point - start, along) / np.maximum(length, tiny), 0, 1
        )
        best = np.minimum(best, np.linalg.norm(point - start - w[..., None] * along, axis=-1))
    return best


def polygon_distance(poly, count, plane_normal, a, b, slack) -> np.ndarray:
    """Distance from each segment ``a b`` (a point where ``a == b``) to each convex polygon
    lying in the plane through its first corner normal to ``plane_normal``; inf for an empty
    polygon."""
    m = poly.shape[1]
    idx = np.arange(m)
    valid = idx[None] < count[:, None]
    nxt = np.where(idx[None] + 1 < count[:, None], idx[None] + 1, 0)
    p_next = np.take_along_axis(poly, nxt[:, :, None], axis=1)
    sides = segment_distance(poly, p_next, a[:, None], b[:, None])
    best = np.where(valid, sides, np.inf).min(axis=1)
    # a segment end over the polygon, or the segment through it
    n = plane_normal
    origin = poly[:, 0]
    ha = np.einsum("pd,pd->p", a - origin, n)
    hb = np.einsum("pd,pd->p", b - origin, n)
    through = ha * hb < 0
    w = np.where(through, ha / np.where(through, ha - hb, 1.0), 0.0)
    pierce = a + w[:, None] * (b - a)
    for q, h in ((a, np.abs(ha)), (b, np.abs(hb)), (pierce, np.where(through, 0.0, np.inf))):
        foot = q - np.einsum("pd,pd->p", q - origin, n)[:, None] * n
        turn = np.einsum("pmd,pd->pm", cross(p_next - poly, foot[:, None] - poly), n)
        over = (count >= 3) & np.all(
            ~valid | (turn >= -slack * np.linalg.norm(p_next - poly, axis=2)), axis=1
        )
        best = np.where(over, np.minimum(best, h), best)
    return best


def least_excess(poly, count, plane_normal, a, line, g, g0, slack) -> np.ndarray:
    """The least of ``q(x) = |P (x - a)|^2 - (g . x + g0)^2`` over each convex polygon, exactly:
    ``P`` removes the component along ``line`` (zero for a point ``a``), so ``q <= 0`` where
    ``x`` is no farther from the line than the affine bound. A quadratic's least over a
    polygon is at its stationary point (when convex there and inside) or on a side, where it
    is a quadratic in one variable."""
    m = poly.shape[1]
    rows = np.arange(len(poly))[:, None]
    idx = np.arange(m)[None]
    valid = idx < count[:, None]
    nxt = np.where(idx + 1 < count[:, None], idx + 1, 0)
    p_next = poly[rows, nxt]
    k = (np.linalg.norm(line, axis=1) > 0.5).astype(float)[:, None]
    u = poly - a[:, None]
    dd = p_next - poly
    eu = np.einsum("pmd,pd->pm", u, line)
    ed = np.einsum("pmd,pd->pm", dd, line)
    l0 = np.einsum("pmd,pd->pm", poly, g) + g0[:, None]
    l1 = np.einsum("pmd,pd->pm", dd, g)
    alpha = np.einsum("pmd,pmd->pm", dd, dd) - k * ed**2 - l1**2
    beta = 2 * (np.einsum("pmd,pmd->pm", u, dd) - k * eu * ed - l0 * l1)
    gamma = np.einsum("pmd,pmd->pm", u, u) - k * eu**2 - l0**2
    best = np.minimum(gamma, alpha + beta + gamma)
    bowl = alpha > 0
    t = np.where(bowl, -beta / np.where(bowl, 2 * alpha, 1.0), -1.0)
    inner = bowl & (t > 0) & (t < 1)
    best = np.where(inner, np.minimum(best, gamma - beta**2 / np.where(bowl, 4 * alpha, 1.0)), best)
    best = np.where(valid, best, np.inf).min(axis=1)
    # the stationary point in the polygon's plane, x = o + s e1 + t e2
    # a frame of the plane from its normal alone (a polygon's first side may be a repeated
    # corner: clipping through a corner emits it twice)
    o = poly[:, 0]
    axis = np.eye(3)[np.argmin(np.abs(plane_normal), axis=1)]
    e1 = cross(plane_normal, axis)
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    e2 = cross(plane_normal, e1)
    y = o - a
    kk = k[:, 0]
    basis = (e1, e2)
    ge = [np.einsum("pd,pd->p", g, v) for v in basis]
    le = [np.einsum("pd,pd->p", line, v) for v in basis]
    go = np.einsum("pd,pd->p", g, o) + g0
    ly = np.einsum("pd,pd->p", line, y)
    h11 = 1 - kk * le[0] ** 2 - ge[0] ** 2
    h22 = 1 - kk * le[1] ** 2 - ge[1] ** 2
    h12 = -kk * le[0] * le[1] - ge[0] * ge[1]
    b1 = np.einsum("pd,pd->p", y, e1) - kk * ly * le[0] - go * ge[0]
    b2 = np.einsum("pd,pd->p", y, e2) - kk * ly * le[1] - go * ge[1]
    det = h11 * h22 - h12**2
    convex = (h11 > 0) & (det > 1e-12) & (count >= 3)
    safe = np.where(convex, det, 1.0)
    s_ = -(h22 * b1 - h12 * b2) / safe
    t_ = -(h11 * b2 - h12 * b1) / safe
    value = np.einsum("pd,pd->p", y, y) - kk * ly**2 - go**2 + b1 * s_ + b2 * t_
    point = o + s_[:, None] * e1 + t_[:, None] * e2
    turn = np.einsum("pmd,pd->pm", cross(p_next - poly, point[:, None] - poly), plane_normal)
    scale = np.linalg.norm(p_next - poly, axis=2)
    inside = convex & np.all(~valid | (turn >= -slack * scale), axis=1)
    return np.where(inside, np.minimum(best, value), best)


def unit_normals(tri):
    n = cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
