"""Force-closure test and quality against slow references (qhull, exact rationals, brute force)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from reference import quality_bruteforce, quality_exact, quality_qhull

import icr
from icr.quality import (
    face_replacement_scores,
    replacement_scores,
    simplex_inverse,
    simplex_qualities,
)

# A hand-built seven-contact form closure of the cube [-1, 1]^3 with torque length 1: one contact
# on each side, a second one on the bottom, all half-way off the side centres so that every
# torque is countered (point, inward normal). Its quality is exactly 1/11.
H = Fraction(1, 2)
CUBE_CONTACTS = [
    ((-1, -H, -H), (1, 0, 0)),
    ((1, H, H), (-1, 0, 0)),
    ((0, -1, 0), (0, 1, 0)),
    ((H, 1, H), (0, -1, 0)),
    ((-H, H, -1), (0, 0, 1)),
    ((H, -H, -1), (0, 0, 1)),
    ((H, H, 1), (0, 0, -1)),
]


def _rational_wrench(p, n):
    px, py, pz = (Fraction(x) for x in p)
    nx, ny, nz = (Fraction(x) for x in n)
    return [nx, ny, nz, py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx]


def _cube_wrenches():
    rational = [_rational_wrench(p, n) for p, n in CUBE_CONTACTS]
    points = np.array([[float(x) for x in p] for p, _ in CUBE_CONTACTS])
    normals = np.array([n for _, n in CUBE_CONTACTS], dtype=float)
    return rational, icr.contact_wrenches(points, normals, np.zeros(3), 1.0)


def test_cube_form_closure_quality_is_exact():
    rational, w = _cube_wrenches()
    q2 = quality_exact(rational)
    assert q2 == Fraction(1, 121)
    assert icr.is_force_closure(w)
    # double precision on order-one data: relative error well below 1e-12
    np.testing.assert_allclose(icr.grasp_quality(w), float(q2) ** 0.5, rtol=1e-12)
    np.testing.assert_allclose(quality_qhull(w), float(q2) ** 0.5, rtol=1e-9)


def test_cube_without_one_finger_is_not_force_closure():
    _, w = _cube_wrenches()
    for k in range(7):
        six = np.delete(w, k, axis=0)
        # six wrenches span at most a 5-dimensional affine hull: the origin is never inside
        assert icr.grasp_quality(np.vstack([six, six[0]])) == 0.0
        assert not icr.is_force_closure(np.vstack([six, six[0]]))


def test_rank_deficient_wrenches_are_not_force_closure():
    rng = np.random.default_rng(3)
    w = rng.normal(size=(7, 6))
    w[:, 5] = 0.0  # no torque about z: the set spans a hyperplane through the origin
    assert not icr.is_force_closure(w)
    assert icr.grasp_quality(w) == 0.0
    assert simplex_inverse(w) is None


def _random_force_closure(rng, k=7):
    while True:
        w = rng.normal(size=(k, 6))
        if quality_qhull(w) > 0.05:
            return w


@pytest.mark.parametrize("seed", range(5))
def test_simplex_quality_matches_qhull_and_bruteforce(seed):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        w = rng.normal(size=(7, 6)) + rng.normal(scale=0.3, size=6)
        ref = quality_qhull(w)
        # qhull's facet offsets carry ~1e-15 relative rounding on order-one data
        np.testing.assert_allclose(icr.grasp_quality(w), ref, atol=1e-12)
        np.testing.assert_allclose(quality_bruteforce(w), ref, atol=1e-10)
        assert icr.is_force_closure(w) == (ref > 0)


@pytest.mark.parametrize("seed", range(3))
def test_hull_quality_of_more_fingers_matches_bruteforce(seed):
    rng = np.random.default_rng(seed)
    for _ in range(5):
        w = rng.normal(size=(8, 6)) + rng.normal(scale=0.3, size=6)
        np.testing.assert_allclose(icr.grasp_quality(w), quality_bruteforce(w), atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_rank_one_replacement_scores_match_recomputation(seed):
    rng = np.random.default_rng(seed)
    w = _random_force_closure(rng)
    inv = simplex_inverse(w)
    cands = rng.normal(size=(200, 6)) * 1.5
    coords = np.hstack([cands, np.ones((200, 1))]) @ inv.T
    scores = replacement_scores(inv, coords, np.arange(7))
    for c in range(200):
        for i in range(7):
            trial = w.copy()
            trial[i] = cands[c]
            # rank-one update and a fresh inverse differ by rounding only (order-one data)
            np.testing.assert_allclose(scores[c, i], icr.grasp_quality(trial), atol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_rank_one_face_scores_match_recomputation(seed):
    rng = np.random.default_rng(seed)
    w = _random_force_closure(rng)
    verts = w[:, None, :] + rng.normal(scale=0.05, size=(7, 3, 6))  # small "faces"
    inv = simplex_inverse(w)
    cands = rng.normal(size=(100, 6)) * 1.5
    cand_verts = cands[:, None, :] + rng.normal(scale=0.05, size=(100, 3, 6))

    def excess(points):  # E_j = h_j - lambda_j(x)
        return inv[:, 6][:, None] - inv @ np.vstack([points.T, np.ones(len(points))])

    owner = np.repeat(np.arange(7), 3)
    cexcess = excess(cand_verts.reshape(-1, 6)).reshape(7, 100, 3).transpose(1, 0, 2)
    coords = (inv @ np.vstack([cands.T, np.ones(100)])).T
    scores = face_replacement_scores(
        inv, coords, excess(verts.reshape(-1, 6)), owner, cexcess, np.arange(7)
    )
    for c in range(100):
        for i in range(7):
            tw, tv = w.copy(), verts.copy()
            tw[i], tv[i] = cands[c], cand_verts[c]
            facets = icr.hull_facets(tw)
            if facets is None or facets.quality <= 0:
                assert scores[c, i] == -np.inf
            else:
                np.testing.assert_allclose(scores[c, i], icr.face_quality(facets, tv), atol=1e-9)


def test_batched_qualities_match_single():
    rng = np.random.default_rng(11)
    w = rng.normal(size=(500, 7, 6)) + rng.normal(scale=0.3, size=6)
    w[7, :, 5] = 0.0  # one rank-deficient grasp in the batch
    batch = simplex_qualities(w)
    single = np.array([icr.grasp_quality(x) for x in w])
    np.testing.assert_allclose(batch, single, atol=1e-13)
    assert batch[7] == 0.0


def test_quality_does_not_depend_on_finger_order():
    rng = np.random.default_rng(5)
    w = _random_force_closure(rng)
    q = icr.grasp_quality(w)
    for _ in range(10):
        np.testing.assert_allclose(icr.grasp_quality(w[rng.permutation(7)]), q, rtol=1e-12)
