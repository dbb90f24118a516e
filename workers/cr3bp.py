"""CR3BP dynamics on numpy arrays: gravity g(r, v), its Jacobians G = dg/dr and H = dg/dv, the
state + costate equations of the mass-optimal indirect method, the switching function S and the Hamiltonian.

Full state y = (r[3], v[3], m, lambda_r[3], lambda_v[3], lambda_m): 14 components, index layout below.
Control law (Pontryagin): u_hat = -lambda_v / |lambda_v|, S = |lambda_v| + lambda_m m / c, throttle 1 if S > 0.
"""
from __future__ import annotations

import numpy as np

R, V, M, LR, LV, LM = slice(0, 3), slice(3, 6), 6, slice(7, 10), slice(10, 13), 13
H_CORIOLIS = np.array([[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # H = dg/dv


def gravity(r: np.ndarray, v: np.ndarray, mu: float) -> np.ndarray:
    """g(r, v): rotating-frame acceleration (gravity + centrifugal + Coriolis); arrays (..., 3)."""
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    rho1 = np.sqrt((x + mu) ** 2 + y**2 + z**2)
    rho2 = np.sqrt((x - 1 + mu) ** 2 + y**2 + z**2)
    k1, k2 = (1 - mu) / rho1**3, mu / rho2**3
    return np.stack([2 * v[..., 1] + x - k1 * (x + mu) - k2 * (x - 1 + mu),
                     -2 * v[..., 0] + y - k1 * y - k2 * y,
                     -k1 * z - k2 * z], axis=-1)


def gravity_gradient(r: np.ndarray, mu: float) -> np.ndarray:
    """G = dg/dr (symmetric, the Hessian of Omega), shape (..., 3, 3)."""
    p1 = r - np.array([-mu, 0.0, 0.0])
    p2 = r - np.array([1 - mu, 0.0, 0.0])
    rho1 = np.linalg.norm(p1, axis=-1)[..., None, None]
    rho2 = np.linalg.norm(p2, axis=-1)[..., None, None]
    eye = np.eye(3)
    G = -(1 - mu) * (eye / rho1**3 - 3 * p1[..., :, None] * p1[..., None, :] / rho1**5)
    G = G - mu * (eye / rho2**3 - 3 * p2[..., :, None] * p2[..., None, :] / rho2**5)
    return G + np.diag([1.0, 1.0, 0.0])


def potential(r: np.ndarray, mu: float) -> np.ndarray:
    """Omega = (x^2 + y^2)/2 + (1 - mu)/rho1 + mu/rho2."""
    rho1 = np.linalg.norm(r - np.array([-mu, 0.0, 0.0]), axis=-1)
    rho2 = np.linalg.norm(r - np.array([1 - mu, 0.0, 0.0]), axis=-1)
    return 0.5 * (r[..., 0] ** 2 + r[..., 1] ** 2) + (1 - mu) / rho1 + mu / rho2


def jacobi(x: np.ndarray, mu: float) -> np.ndarray:
    """Jacobi constant C = 2 Omega - v^2 of a state (..., >=6)."""
    return 2 * potential(x[..., 0:3], mu) - np.sum(x[..., 3:6] ** 2, axis=-1)


def energy(x: np.ndarray, mu: float) -> np.ndarray:
    """The paper's specific energy E = v^2/2 - Omega = -C/2."""
    return -0.5 * jacobi(x, mu)


def coast_rhs(x: np.ndarray, mu: float) -> np.ndarray:
    """Ballistic flow of a 6-D state (..., 6)."""
    return np.concatenate([x[..., 3:6], gravity(x[..., 0:3], x[..., 3:6], mu)], axis=-1)


def switching_function(y: np.ndarray, c: float) -> np.ndarray:
    return np.linalg.norm(y[..., LV], axis=-1) + y[..., LM] * y[..., M] / c


def throttle(y: np.ndarray, c: float) -> np.ndarray:
    return (switching_function(y, c) > 0).astype(float)


def optimal_rhs(y: np.ndarray, mu: float, tmax, c: float, sigma=None) -> np.ndarray:
    """d/dt of the 14-D state+costate (..., 14) under the bang-bang law; sigma (throttle) defaults to S > 0."""
    y = np.asarray(y, dtype=float)
    if sigma is None:
        sigma = throttle(y, c)
    rates = optimal_rhs_components(np.ascontiguousarray(np.moveaxis(y, -1, 0)), mu, tmax, c, sigma)
    return np.stack(np.broadcast_arrays(*rates), axis=-1)


def optimal_rhs_components(y, mu: float, tmax, c: float, sigma) -> list:
    """optimal_rhs on the components y[0], ..., y[13] (arrays of one shape): the 14 rates. Written out component
    by component, the costate rate -G lambda_v without forming G (3x3 matrices per state made a batch cost 6x as
    much, and the DOP853 reference evaluates it ~15 times per step)."""
    x, yy, z, vx, vy, vz, m, lrx, lry, lrz, lvx, lvy, lvz = y[:13]
    T = sigma * tmax
    nlv = np.sqrt(lvx * lvx + lvy * lvy + lvz * lvz)
    ax, ay, az = x + 2 * vy, yy - 2 * vx, 0.0                     # centrifugal + Coriolis
    gx, gy, gz = lvx, lvy, 0.0                                    # G lambda_v: the diag(1, 1, 0) part
    for cx, k in ((-mu, 1 - mu), (1 - mu, mu)):
        px = x - cx
        rho2 = px * px + yy * yy + z * z
        a3 = k / (rho2 * np.sqrt(rho2))
        ax, ay, az = ax - a3 * px, ay - a3 * yy, az - a3 * z
        b = 3 * a3 / rho2 * (px * lvx + yy * lvy + z * lvz)
        gx, gy, gz = gx - a3 * lvx + b * px, gy - a3 * lvy + b * yy, gz - a3 * lvz + b * z
    f = T / (m * nlv)
    return [vx, vy, vz, ax - f * lvx, ay - f * lvy, az - f * lvz, -T / c, -gx, -gy, -gz,
            -lrx + 2 * lvy, -lry - 2 * lvx, -lrz, -nlv * T / (m * m)]


def state_rate(y: np.ndarray, mu: float, tmax: float, c: float) -> np.ndarray:
    """d(r, v)/dt of full states y (..., 14) under the bang-bang law (cheaper than optimal_rhs)."""
    lv = y[..., LV]
    T = np.where(switching_function(y, c) > 0, tmax, 0.0) / y[..., M]
    acc = gravity(y[..., R], y[..., V], mu) - T[..., None] * lv / np.linalg.norm(lv, axis=-1, keepdims=True)
    return np.concatenate([y[..., V], acc], axis=-1)


def hamiltonian(y: np.ndarray, mu: float, tmax: float, c: float, sigma=None) -> np.ndarray:
    """H = lambda_r.v + lambda_v.g - S T / m (constant along an optimal arc, continuous at switches)."""
    if sigma is None:
        sigma = throttle(y, c)
    g = gravity(y[..., R], y[..., V], mu)
    S = switching_function(y, c)
    return (np.sum(y[..., LR] * y[..., V], axis=-1) + np.sum(y[..., LV] * g, axis=-1)
            - S * sigma * tmax / y[..., M])


def rotating_to_inertial(t: np.ndarray, x: np.ndarray, mu: float, center: int = 0) -> np.ndarray:
    """States x (n, 6) of the rotating frame at times t (n,) [NU] in the inertial frame centred on primary 0 (at
    (-mu, 0, 0)) or 1 (at (1 - mu, 0, 0)) that coincides with the rotating one at t = 0 (both rotate about z at
    unit rate): r_i = R(t) (r - r_c), v_i = R(t) (v + z x r); the primaries' own motion is the frame's."""
    t, x = np.asarray(t, float), np.atleast_2d(np.asarray(x, float))
    r = x[:, 0:3] - np.array([-mu if center == 0 else 1.0 - mu, 0.0, 0.0])
    v = x[:, 3:6] + np.column_stack([-x[:, 1], x[:, 0], np.zeros(len(x))])   # v + z x r (about the barycentre)
    if center == 1:
        v = v - np.array([0.0, 1.0 - mu, 0.0])                              # minus the secondary's velocity
    else:
        v = v - np.array([0.0, -mu, 0.0])                                   # minus the primary's velocity
    c, s = np.cos(t), np.sin(t)

    def rot(a):
        return np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1], a[:, 2]])
    return np.hstack([rot(r), rot(v)])


def inertial_to_rotating(t: np.ndarray, x: np.ndarray, mu: float, center: int = 0) -> np.ndarray:
    """The inverse of rotating_to_inertial."""
    t, x = np.asarray(t, float), np.atleast_2d(np.asarray(x, float))
    c, s = np.cos(t), np.sin(t)

    def unrot(a):
        return np.column_stack([c * a[:, 0] + s * a[:, 1], -s * a[:, 0] + c * a[:, 1], a[:, 2]])
    r = unrot(x[:, 0:3]) + np.array([-mu if center == 0 else 1.0 - mu, 0.0, 0.0])
    v = unrot(x[:, 3:6]) + np.array([0.0, -mu if center == 0 else 1.0 - mu, 0.0])
    v = v - np.column_stack([-r[:, 1], r[:, 0], np.zeros(len(r))])
    return np.hstack([r, v])
