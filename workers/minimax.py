"""The steps of the screening's match refinement over (tau_s, tau_f): the exact minimax step on the inf-norm of
the terminal residual (a 3-variable LP solved at its vertices), the least-squares step, and a fast max |a|."""
from __future__ import annotations

from itertools import combinations

import numpy as np


def _vertex_candidates():
    """Index sets of the minimax LP's vertices, by which constraints are active. Interior of the box: three
    residuals of equal magnitude, f_i = s_j f_j = s_l f_l (f_k = c_k + a_k . p; one sign fixed, as the flipped
    system has the same p). On an edge p_e = +-box_e: two, f_i = s_k f_k. And the four corners."""
    tri = np.array(list(combinations(range(6), 3)))
    signs = np.array([(sj, sl) for sj in (1.0, -1.0) for sl in (1.0, -1.0)])
    interior = (np.repeat(tri, len(signs), axis=0), np.tile(signs, (len(tri), 1)))
    pairs = np.array(list(combinations(range(6), 2)))
    edges = np.array([(e, side, i, k, sk) for e in (0, 1) for side in (1.0, -1.0) for i, k in pairs
                      for sk in (1.0, -1.0)])
    corners = np.array([(a, b) for a in (1.0, -1.0) for b in (1.0, -1.0)])
    return interior, edges, corners


(_TRI, _TRI_SIGNS), _EDGES, _CORNERS = _vertex_candidates()
_I, _J, _L = _TRI.T
_SJ, _SL = _TRI_SIGNS.T
_E, _SIDE, _EI, _EK, _SK = _EDGES.T
_E, _EI, _EK = _E.astype(int), _EI.astype(int), _EK.astype(int)
_Q = 1 - _E                                            # the free variable along the edge


def minimax_step(c: np.ndarray, A: np.ndarray, box: np.ndarray) -> np.ndarray:
    """argmin_p max_k |c_k + (A p)_k| subject to |p_j| <= box_j, for c (6,), A (6, 2), box (2,), or a stack of
    them ((n, 6), (n, 6, 2), (n, 2) -> (n, 2)): a 3-variable LP (p, t) whose optimum lies at a vertex. Every
    vertex's p is computed at once (80 interior points, each a 2x2 system by Cramer's rule; 120 edge points,
    each one division; 4 corners) and the objective evaluated at those inside the box: the smallest is the LP's
    optimum (204 candidates; enumerating all triples of the 16 constraints with a feasibility test each cost
    2.5x as much)."""
    if np.ndim(c) == 1:
        return minimax_step(c[None], A[None], np.asarray(box)[None])[0]
    c, box = c[:, :, None], box[:, None, :]                     # (n, 6, 1), (n, 1, 2)
    u = A[:, _I] - _SJ[:, None] * A[:, _J]           # f_i = s_j f_j  ->  u . p = g
    v = A[:, _I] - _SL[:, None] * A[:, _L]           # f_i = s_l f_l  ->  v . p = h
    g, h = _SJ * c[:, _J, 0] - c[:, _I, 0], _SL * c[:, _L, 0] - c[:, _I, 0]
    det = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    ok = np.abs(det) > 1e-14
    inv = 1.0 / np.where(ok, det, 1.0)
    interior = np.stack([(g * v[..., 1] - u[..., 1] * h) * inv, (u[..., 0] * h - g * v[..., 0]) * inv], axis=2)
    fixed = _SIDE * box[:, 0, _E]                    # on the edge p_e = fixed: f_i = s_k f_k in the free p_q
    coef = A[:, _EI, _Q] - _SK * A[:, _EK, _Q]
    rhs = _SK * (c[:, _EK, 0] + A[:, _EK, _E] * fixed) - (c[:, _EI, 0] + A[:, _EI, _E] * fixed)
    on = np.abs(coef) > 1e-14
    q = rhs / np.where(on, coef, 1.0)
    edge = np.where((_E == 0)[None, :, None], np.stack([fixed, q], axis=2), np.stack([q, fixed], axis=2))
    P = np.concatenate([interior, edge, np.broadcast_to(_CORNERS * box, (len(c), 4, 2))], axis=1)
    valid = np.concatenate([ok, on, np.ones((len(c), 4), dtype=bool)], axis=1)
    valid &= np.all(np.abs(P) <= box * (1 + 1e-12), axis=2)
    F = np.abs(c[:, None, :, 0] + np.einsum("nvj,nkj->nvk", P, A)).max(axis=2)
    return P[np.arange(len(c)), np.argmin(np.where(valid, F, np.inf), axis=1)]


def least_squares_step(r: np.ndarray, A: np.ndarray, _box) -> np.ndarray:
    """argmin_p |r + A p|_2 for stacks r (n, 6), A (n, 6, 2), by the pseudo-inverse (a flat valley leaves A near
    rank one)."""
    return -np.einsum("nij,nj->ni", np.linalg.pinv(A), r)


def abs_max(a: np.ndarray) -> np.ndarray:
    """max |a[:, i]| over the few columns of a (elementwise: numpy's reduction along a short axis is slower)."""
    out = np.abs(a[:, 0])
    for i in range(1, a.shape[1]):
        np.maximum(out, np.abs(a[:, i]), out=out)
    return out
