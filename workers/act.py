"""Adjoint control transformation (ACT): physical control variables at t0 (phi, phi_dot, beta, beta_dot, S,
S_dot) -> initial costates (lambda_r0, lambda_v0), with lambda_m0 = -1; its inverse (act_controls_of), and the map
from a state and costate back to (phi, beta, S).

Spacecraft frame: v_hat = v/|v|, h_hat = (r x v)/|r x v| (r about the barycentre), w_hat = h_hat x v_hat;
R = [v_hat | w_hat | h_hat] maps spacecraft-frame vectors to the CR3BP frame. phi is the in-plane angle from
v_hat toward w_hat, beta the out-of-plane angle toward h_hat.
"""
from __future__ import annotations

import numpy as np

from . import cr3bp

ACT_NAMES = ("phi", "phi_dot", "beta", "beta_dot", "S", "S_dot")
PHI, PHI_DOT, BETA, BETA_DOT, S, S_DOT = range(len(ACT_NAMES))      # their positions in a controls array


def frame(r: np.ndarray, v: np.ndarray, vdot: np.ndarray):
    """R and dR/dt of the velocity-aligned spacecraft frame (r, v, vdot: (..., 3))."""
    def unit_and_rate(a, adot):
        n = np.linalg.norm(a, axis=-1, keepdims=True)
        return a / n, adot / n - a * np.sum(a * adot, axis=-1, keepdims=True) / n**3

    v_hat, v_hat_dot = unit_and_rate(v, vdot)
    h_hat, h_hat_dot = unit_and_rate(np.cross(r, v), np.cross(r, vdot))
    w_hat = np.cross(h_hat, v_hat)
    w_hat_dot = np.cross(h_hat_dot, v_hat) + np.cross(h_hat, v_hat_dot)
    return np.stack([v_hat, w_hat, h_hat], axis=-1), np.stack([v_hat_dot, w_hat_dot, h_hat_dot], axis=-1)


def act_costates(controls: np.ndarray, x0: np.ndarray, tmax: float, c: float, mu: float,
                 m0: float = 1.0, lambda_m0: float = -1.0) -> np.ndarray:
    """Map controls (n, 6) in ACT_NAMES order at the state x0 (6,) to lambda0 (n, 7)."""
    controls = np.atleast_2d(np.asarray(controls, dtype=float))
    phi, phid, beta, betad, S, Sd = controls.T
    n = len(controls)
    r, v = np.broadcast_to(x0[0:3], (n, 3)), np.broadcast_to(x0[3:6], (n, 3))
    u_sc = np.stack([np.cos(phi) * np.cos(beta), np.sin(phi) * np.cos(beta), np.sin(beta)], axis=-1)
    u_sc_dot = np.stack([-np.sin(phi) * phid * np.cos(beta) - np.cos(phi) * np.sin(beta) * betad,
                         np.cos(phi) * phid * np.cos(beta) - np.sin(phi) * np.sin(beta) * betad,
                         np.cos(beta) * betad], axis=-1)
    T = np.where(S > 0, tmax, 0.0)                      # throttle from the sign of S at t0
    # u_hat needs R, but R's rate needs v_dot, which contains the thrust along u_hat: R itself does not.
    R0, _ = frame(r, v, np.zeros_like(v))
    u_hat = np.einsum("nij,nj->ni", R0, u_sc)
    vdot = cr3bp.gravity(r, v, mu) + (T / m0)[:, None] * u_hat
    R, Rdot = frame(r, v, vdot)
    u_hat_dot = np.einsum("nij,nj->ni", Rdot, u_sc) + np.einsum("nij,nj->ni", R, u_sc_dot)
    lv_norm = S - lambda_m0 * m0 / c
    mdot = -T / c
    lmdot = -lv_norm * T / m0**2
    lv_norm_dot = Sd - lambda_m0 * mdot / c - lmdot * m0 / c
    lam_v = -lv_norm[:, None] * u_hat
    lam_v_dot = -lv_norm_dot[:, None] * u_hat - lv_norm[:, None] * u_hat_dot
    lam_r = -lam_v_dot - lam_v @ cr3bp.H_CORIOLIS
    return np.concatenate([lam_r, lam_v, np.full((n, 1), lambda_m0)], axis=1)


def thrust_angles(y: np.ndarray, mu: float, tmax: float, c: float):
    """(phi, beta, S) of full states y (..., 14): the inverse of the ACT at a single instant."""
    y = np.asarray(y, dtype=float)
    r, v = y[..., 0:3], y[..., 3:6]
    R, _ = frame(r, v, np.zeros_like(v))
    u_hat = -y[..., 10:13] / np.linalg.norm(y[..., 10:13], axis=-1, keepdims=True)
    u_sc = np.einsum("...ji,...j->...i", R, u_hat)
    beta = np.arcsin(np.clip(u_sc[..., 2], -1, 1))
    phi = np.mod(np.arctan2(u_sc[..., 1], u_sc[..., 0]), 2 * np.pi)
    return phi, beta, cr3bp.switching_function(y, c)


def act_controls_of(lam0: np.ndarray, x0: np.ndarray, tmax: float, c: float, mu: float,
                    m0: float = 1.0) -> np.ndarray:
    """The inverse of act_costates: controls (n, 6) in ACT_NAMES order (phi in [0, 2 pi)) of initial costates
    lam0 (n, 7) at the state x0 (6,). The rates come from the costate equations at t0, lambda_v_dot = -lambda_r -
    H lambda_v, with the throttle from the sign of S, as in act_costates."""
    lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
    n = len(lam0)
    lam_r, lam_v, lam_m = lam0[:, 0:3], lam0[:, 3:6], lam0[:, 6]
    r, v = np.broadcast_to(x0[0:3], (n, 3)), np.broadcast_to(x0[3:6], (n, 3))
    lv_norm = np.linalg.norm(lam_v, axis=1)
    S = lv_norm + lam_m * m0 / c
    T = np.where(S > 0, tmax, 0.0)
    u_hat = -lam_v / lv_norm[:, None]
    R, Rdot = frame(r, v, cr3bp.gravity(r, v, mu) + (T / m0)[:, None] * u_hat)
    lam_v_dot = -lam_r - lam_v @ cr3bp.H_CORIOLIS
    lv_norm_dot = np.sum(lam_v * lam_v_dot, axis=1) / lv_norm
    u_hat_dot = -lam_v_dot / lv_norm[:, None] + lam_v * (lv_norm_dot / lv_norm**2)[:, None]
    u_sc = np.einsum("nji,nj->ni", R, u_hat)
    u_sc_dot = np.einsum("nji,nj->ni", R, u_hat_dot - np.einsum("nij,nj->ni", Rdot, u_sc))
    beta = np.arcsin(np.clip(u_sc[:, 2], -1, 1))
    phi = np.mod(np.arctan2(u_sc[:, 1], u_sc[:, 0]), 2 * np.pi)
    in_plane = u_sc[:, 0] ** 2 + u_sc[:, 1] ** 2
    phid = (u_sc[:, 0] * u_sc_dot[:, 1] - u_sc[:, 1] * u_sc_dot[:, 0]) / in_plane
    betad = u_sc_dot[:, 2] / np.sqrt(in_plane)
    mdot, lmdot = -T / c, -lv_norm * T / m0**2
    Sd = lv_norm_dot + lam_m * mdot / c + lmdot * m0 / c
    return np.stack([phi, phid, beta, betad, S, Sd], axis=1)
