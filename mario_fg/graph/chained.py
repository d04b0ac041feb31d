"""The learned graph's initial guess: the network's trajectory chained at a fixed attitude.

With the keyframe attitudes R_k (R_W_B) held at the attitude estimate's, every learned factor
of the graph (the ``factors.batched`` rows of the displacement, body-velocity and
heading-velocity families: TLIO / EqNIO displacements, AirIO / RoNIN velocities, gait cues) is
linear in the keyframe positions p_k (m, W) and velocities v_k (m/s, W):

    W (R_z(theta_i)^T (p_j - p_i) - d_hat),   W (R_j^T v_j - v_hat),   W (R_z(theta_j)^T v_j - v_hat),

and so is the translational part of each primary-IMU preintegration at zero bias
(g = (0, 0, -9.81) m/s^2, dV_k and dP_k in the frame of keyframe k):

    v_k+1 = v_k + g dt + R_k dV_k,   p_k+1 = p_k + v_k dt + g dt^2 / 2 + R_k dP_k.

:func:`chained_states` solves these in one sparse weighted least-squares problem, with the
start state as a prior and, with a barometer, the baro altitude changes as vertical positions:
the network's displacements (or integrated velocities) chained, tied together by the IMU.
The IMU rows get the noise of an acceleration error ``ACCEL_SIGMA`` (bias and tilt: 1 deg of
tilt is 0.17 m/s^2), so the network governs the trajectory beyond a few keyframes.

With the magnetometer, :func:`mag_globals` fits the azimuth of magnetic north psi0 and the hard
iron to the graph's field-heading rows at the same attitudes (from psi0 of the first sample and no
hard iron the global solve spent its iterations on them), and before that the heading drift of the
attitude estimate, by which the attitudes are turned (``GraphConfig.mag_heading_knot_s``).
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from factors._math import rot_z, wrap_angle
from factors.heading import heading
from factors.mag_field import mag_field_residual
from factors.noise import DEFAULT_ROBUST_K
from mario_fg.estimate.strapdown import NavState
from mario_fg.graph.builder import GRAVITY, ClassicalGraph

LEARNED_FAMILIES = ("displacement", "body_velocity", "heading_velocity")
ACCEL_SIGMA = 0.3
"""m/s^2: error of the zero-bias IMU acceleration at the estimated attitude (bias, tilt, noise)."""


class _Rows:
    """Whitened linear rows A x = b over x = [p_0..p_n-1, v_0..v_n-1] (3 each), as sparse triplets."""

    def __init__(self, n: int) -> None:
        self.n, self.rows, self.cols, self.vals, self.b = n, [], [], [], []
        self.m = 0

    def add(self, blocks: list[tuple[str, np.ndarray, np.ndarray]], rhs: np.ndarray) -> None:
        """Rows K x 3: sum over blocks (state 'p' or 'v', keyframes (K,), coefficients (K,3,3)) = rhs (K,3)."""
        K = len(rhs)
        r = self.m + np.arange(3 * K).reshape(K, 3)
        for state, k, C in blocks:
            c = (0 if state == "p" else 3 * self.n) + 3 * np.asarray(k)[:, None] + np.arange(3)
            self.rows.append(np.repeat(r, 3, axis=1).ravel())
            self.cols.append(np.tile(c, (1, 3)).ravel())
            self.vals.append(np.asarray(C, dtype=np.float64).ravel())
        self.b.append(np.asarray(rhs, dtype=np.float64).ravel())
        self.m += 3 * K

    def solve(self) -> np.ndarray:
        A = sp.csr_matrix((np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))), shape=(self.m, 6 * self.n))
        b = np.concatenate(self.b)
        return spsolve((A.T @ A).tocsc(), A.T @ b)


def _index(keys: np.ndarray) -> np.ndarray:
    return np.array([gtsam.Symbol(int(k)).index() for k in keys], dtype=int)


def has_learned_rows(cg: ClassicalGraph) -> bool:
    """Whether the graph holds factors :func:`chained_states` chains (learned displacements or velocities)."""
    return any(len(cg.batches.rows(f)[0]) for f in LEARNED_FAMILIES)


def chained_states(
    cg: ClassicalGraph, attitude: np.ndarray, start: NavState, pos_sigma: float, vel_sigma: float, baro_sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """Keyframe positions (n,3) m and velocities (n,3) m/s in W at the keyframe attitudes ``attitude``
    (n,3,3) R_W_B; the start state is held with sigmas ``pos_sigma`` (m) and ``vel_sigma`` (m/s),
    the baro altitude changes (when the graph has the barometer) with ``baro_sigma`` (m)."""
    n = len(cg.kf_t)
    rows = _Rows(n)
    eye = np.broadcast_to(np.eye(3), (1, 3, 3))
    rows.add([("p", [0], eye / pos_sigma)], start.p[None] / pos_sigma)
    rows.add([("v", [0], eye / vel_sigma)], start.v[None] / vel_sigma)
    k = np.arange(n - 1)
    dt = np.array([p.deltaTij() for p in cg.imu1.pims])
    dV = np.einsum("kij,kj->ki", attitude[:-1], np.array([p.deltaVij() for p in cg.imu1.pims]))
    dP = np.einsum("kij,kj->ki", attitude[:-1], np.array([p.deltaPij() for p in cg.imu1.pims]))
    g = np.array([0.0, 0.0, -GRAVITY])
    unit = np.broadcast_to(np.eye(3), (n - 1, 3, 3))
    wv = (1.0 / (ACCEL_SIGMA * dt))[:, None, None]
    rows.add([("v", k + 1, unit * wv), ("v", k, -unit * wv)], (g * dt[:, None] + dV) * wv[:, :, 0])
    wp = (1.0 / (0.5 * ACCEL_SIGMA * dt**2))[:, None, None]
    rows.add(
        [("p", k + 1, unit * wp), ("p", k, -unit * wp), ("v", k, -unit * dt[:, None, None] * wp)],
        (0.5 * g * dt[:, None] ** 2 + dP) * wp[:, :, 0],
    )
    for family in LEARNED_FAMILIES:
        keys, z, W = cg.batches.rows(family)
        if not len(keys):
            continue
        if family == "displacement":
            i, j = _index(keys[:, 0]), _index(keys[:, 1])
            C = W @ np.swapaxes(rot_z(heading(attitude[i])), 1, 2)
            rows.add([("p", j, C), ("p", i, -C)], np.einsum("kij,kj->ki", W, z))
            continue
        j = _index(keys[:, 0])
        R = attitude[j] if family == "body_velocity" else rot_z(heading(attitude[j]))
        rows.add([("v", j, W @ np.swapaxes(R, 1, 2))], np.einsum("kij,kj->ki", W, z))
    if cg.has_baro and cg.baro_altitude is not None:
        # vertical rows only: the x and y coefficients are zero
        C = np.zeros((n, 3, 3))
        C[:, 2, 2] = 1.0 / baro_sigma
        rhs = np.zeros((n, 3))
        rhs[:, 2] = (start.p[2] + cg.baro_altitude - cg.baro_altitude[0]) / baro_sigma
        rows.add([("p", np.arange(n), C)], rhs)
    x = rows.solve()
    return x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3)


MAG_GLOBALS_MAX_ITERATIONS = 50
HEADING_DRIFT_RATE_SIGMA = 0.01
"""rad/s: prior on the heading drift rate between two heading knots of :func:`mag_globals` (the
vertical component of a gyro bias; the simulated biases reach 0.01 rad/s)."""


@dataclass
class MagGlobals:
    """The magnetometer's global states at a fixed attitude: azimuth of magnetic north ``psi0``
    (rad, CCW from W +X), the ``hard_iron`` (3,) uT (sensor frame), and the ``heading`` (n,) rad by
    which to turn each keyframe attitude about W's up for the field to point north (0 without knots)."""

    psi0: float
    hard_iron: np.ndarray
    heading: np.ndarray


def _hat_weights(t: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """(len(t), len(knots)) linear-interpolation weights of the times ``t`` between ``knots``."""
    j = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    a = np.clip((t - knots[j]) / (knots[j + 1] - knots[j]), 0.0, 1.0)
    M = np.zeros((len(t), len(knots)))
    M[np.arange(len(t)), j] = 1.0 - a
    M[np.arange(len(t)), j + 1] = a
    return M


def folded_knots(correction: np.ndarray) -> np.ndarray:
    """The knots' heading ``correction`` (rad, after the first knot's 0) with every knot-to-knot
    change folded into [-pi, pi). The magnetometer residuals are periodic in heading, so a fit can
    turn a whole circle between two knots and stay there: the attitude estimate's heading drifts
    by whole turns over 20 minutes (0.3 deg/s on a walk), and on a 20-min walk (seed 9892) the fit
    from a zero correction turned -346 deg between 480 and 540 s, every later row a turn off the
    gyro's heading. A real change between knots is the gyro bias's drift, a few degrees."""
    return np.cumsum(wrap_angle(np.diff(np.r_[0.0, correction])))


def mag_globals(
    cg: ClassicalGraph, attitude: np.ndarray, R_B_S: np.ndarray, hard_iron_sigma: float, knot_s: float | None = None, rel_tol: float = 1e-6
) -> MagGlobals | None:
    """psi0, the hard iron and (with ``knot_s``) a heading correction that fit the graph's
    magnetometer field-heading rows at the keyframe attitudes ``attitude`` (n,3,3) R_W_B,
    Cauchy-weighted, with the hard iron's prior (zero, ``hard_iron_sigma`` uT); None without such rows.

    The heading correction is piecewise linear in time between knots every ``knot_s`` seconds,
    zero at the first keyframe (psi0 takes a constant offset), each knot-to-knot change held by
    :data:`HEADING_DRIFT_RATE_SIGMA` * ``knot_s``: the heading the attitude estimate's gyro drifted by,
    as the magnetometer sees it. A hard iron turns the azimuth by an amount that depends on the
    body's heading, a drift by one that depends on time, so the two separate once the wearer turns.
    Levenberg-Marquardt from psi0 = the rows' mean azimuth, no hard iron and no correction, each
    step kept only when it lowers the robust cost, until a step lowers it by less than ``rel_tol``:
    the azimuth is far from linear in a hard iron of the field's size (~50 uT), and plain
    Gauss-Newton steps ran off (a 300-s ``mixed`` recording: 6 steps to a 570 uT hard iron and a
    worse fit than none, which the graph's solve then took 47 iterations to undo). Where the fit
    left a knot-to-knot change of half a turn or more, it is run again from the correction with those
    changes folded (:func:`folded_knots`) and kept if the cost is lower.
    """
    keys, m_S, W = cg.batches.rows("mag_field_heading")
    if not len(keys):
        return None
    k = _index(keys[:, 0])
    R = attitude[k]
    tau = cg.kf_t - cg.kf_t[0]
    span = float(tau[-1])
    n_knots = int(np.ceil(span / knot_s)) + 1 if knot_s and span > 0 else 1
    hats_kf = _hat_weights(tau, np.linspace(0.0, span, n_knots))[:, 1:] if n_knots > 1 else np.zeros((len(tau), 0))
    hats = hats_kf[k]  # each row at its keyframe's time
    w_info = W[:, 0, 0] ** 2
    k2 = DEFAULT_ROBUST_K["cauchy"] ** 2
    n_par = 4 + n_knots - 1
    prior = np.zeros((n_par, n_par))
    prior[1:4, 1:4] = np.eye(3) / hard_iron_sigma**2
    if n_knots > 1:
        D = (np.eye(n_knots)[1:] - np.eye(n_knots)[:-1])[:, 1:]
        prior[4:, 4:] = D.T @ D / (HEADING_DRIFT_RATE_SIGMA * knot_s) ** 2

    def cost(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        r, _, H_psi, H_h = mag_field_residual(R, x[0], m_S, x[1:4], R_B_S)
        r = wrap_angle(r[:, 0] + hats @ x[4:])
        s = w_info * r**2
        J = np.concatenate([H_psi[:, 0], H_h[:, 0], hats], axis=1)
        return 0.5 * k2 * float(np.log1p(s / k2).sum()) + 0.5 * float(x @ prior @ x), r, J, w_info * k2 / (k2 + s)

    def descend(x: np.ndarray) -> tuple[np.ndarray, float]:
        c, r, J, w = cost(x)
        lam = 1e-4
        for _ in range(MAG_GLOBALS_MAX_ITERATIONS):
            A = J.T @ (w[:, None] * J) + prior
            b = -J.T @ (w * r) - prior @ x
            while lam < 1e10:
                step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-9), b)
                trial = cost(x + step)
                if trial[0] < c:
                    break
                lam *= 10.0
            else:
                break
            decrease = c - trial[0]
            x, (c, r, J, w) = x + step, trial
            lam = max(lam / 10.0, 1e-9)
            if decrease <= rel_tol * c:
                break
        return x, c

    x = np.zeros(n_par)
    r0 = mag_field_residual(R, 0.0, m_S, x[1:4], R_B_S)[0][:, 0]
    x[0] = np.arctan2(np.sin(r0).sum(), np.cos(r0).sum())
    x, c = descend(x)
    folded = folded_knots(x[4:])
    if np.any(np.abs(folded - x[4:]) > 1e-9):
        x_folded, c_folded = descend(np.r_[x[:4], folded])
        if c_folded < c:
            x = x_folded
    return MagGlobals(psi0=float(wrap_angle(x[0])), hard_iron=x[1:4], heading=hats_kf @ x[4:])
