"""Batched linearisation of the custom factor families: one numpy pass per family.

A Python ``CustomFactor`` costs 8-25 us per linearisation and about as much per error
evaluation (the callback, the unpacking of ``gtsam.Values`` and numpy overhead on 3x3 arrays;
docs/factors.md). :class:`FactorBatches` records, next to every per-factor ``CustomFactor`` it
adds to a graph, the same factor as a row of its family: keys, measurement, square-root
information and robust kernel. In a Levenberg-Marquardt solve (``mario_fg.solver``) those
factors are left out of the graph's own linearisation and evaluated instead per family in one
vectorised call of the factor's ``*_residual`` function:

* error: sum of 0.5 |W r|^2 (Gaussian) or rho(|W r|) (robust kernel rho) over the rows;
* linearisation: gtsam ``JacobianFactor``s with the whitened Jacobians and right-hand side,
  reweighted by sqrt(w(|W r|)) under a robust kernel, exactly as gtsam's
  ``NoiseModelFactor::linearize`` with ``noiseModel::Robust`` (block reweighting); rows of one
  family with the same keys (e.g. several magnetometer samples at one keyframe) share one
  linear factor, which is the same least-squares term.

The per-factor versions stay in the graph, so incremental smoothers, marginal covariances and
sub-graphs see an unchanged graph. Families: displacement (TLIO, EqNIO), body velocity
(AirIO), heading velocity (RoNIN, gait cue), magnetometer yaw and magnetometer field heading
on poses, and the orientation smoother's magnetometer heading on Rot3 states.
Zero velocity and the barometer are built-in gtsam factors already (no Python callback).
Values: Pose3 states by ``gtsam.utilities.extractPose3`` (one call for all), Vector states by
``extractVectors`` per key letter, Rot3 states and Doubles one by one (~3 us per key).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial

import gtsam
import numpy as np

from factors.learned import displacement_factor, displacement_residual
from factors.mag_field import mag_field_heading_factor, mag_field_residual
from factors.magnetometer import mag_yaw_factor, mag_yaw_residual
from factors.noise import DEFAULT_ROBUST_K, RobustKernel, robustify, sigmas_noise
from factors.orientation import mag_heading_factor, mag_heading_residual
from factors.velocity import body_velocity_factor, body_velocity_residual, heading_velocity_factor, heading_velocity_residual

POSE, ROT3, VECTOR, DOUBLE = "pose", "rot3", "vector", "double"
_KEY_CHAR_SHIFT = 56
"""gtsam.Symbol keeps its letter in the top 8 bits of the 64-bit key."""


def _kernel(robust: RobustKernel, robust_k: float | None) -> tuple[str, float] | gtsam.noiseModel.mEstimator.Base | None:
    """(name, k) for the kernels of ``factors.noise.robustify`` given by name, else the mEstimator itself."""
    if robust is None or not isinstance(robust, str):
        return robust
    name = robust.lower()
    return name, DEFAULT_ROBUST_K[name] if robust_k is None else float(robust_k)


def _weight_and_loss(kernel, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Robust weight w(e) and loss rho(e) of whitened residual norms ``e`` (gtsam's mEstimator formulas)."""
    if kernel is None:
        return np.ones_like(e), 0.5 * e * e
    if isinstance(kernel, tuple):
        name, k = kernel
        if name == "huber":
            inside = e <= k
            return np.where(inside, 1.0, k / np.maximum(e, k)), np.where(inside, 0.5 * e * e, k * e - 0.5 * k * k)
        k2 = k * k
        return k2 / (k2 + e * e), 0.5 * k2 * np.log1p(e * e / k2)
    return np.array([kernel.weight(float(x)) for x in e]), np.array([kernel.loss(float(x)) for x in e])


@dataclass
class _Family:
    """One factor family: how to evaluate it and the rows recorded so far."""

    name: str
    kinds: tuple[str, ...]
    residual: Callable[..., tuple]
    dim: int
    indices: list[int] = field(default_factory=list)
    keys: list[tuple[int, ...]] = field(default_factory=list)
    meas: list = field(default_factory=list)
    consts: list = field(default_factory=list)
    sqrt_info: list[np.ndarray] = field(default_factory=list)
    kernels: list = field(default_factory=list)
    remake: list[Callable[[float], gtsam.NonlinearFactor] | None] = field(default_factory=list)
    """Per row, the factor's constructor given a new 1-D sigma (families with a scalar sigma)."""


def _displacement(states: list, meas: np.ndarray, _consts) -> tuple:
    (R_i, p_i), (R_j, p_j) = states
    r, H_i, H_j = displacement_residual(R_i, p_i, R_j, p_j, meas)
    return r, [H_i, H_j]


def _pose_velocity(residual: Callable) -> Callable:
    def evaluate(states: list, meas: np.ndarray, _consts) -> tuple:
        (R, _), v = states
        r, H_pose, H_vel = residual(R, v, meas)
        return r, [H_pose, H_vel]

    return evaluate


def _mag_yaw(states: list, meas: np.ndarray, _consts) -> tuple:
    (R, _), psi0 = states
    r, H_pose, H_psi0 = mag_yaw_residual(R, psi0, meas)
    return r, [H_pose, H_psi0]


def _mag_heading(states: list, meas: np.ndarray, _consts) -> tuple:
    (R,) = states
    r, J = mag_heading_residual(R, meas)
    return r, [J]


def _mag_field(states: list, meas: np.ndarray, consts) -> tuple:
    (R, _), psi0, hard_iron = states
    r, H_pose, H_psi0, H_iron = mag_field_residual(R, psi0, meas, hard_iron, consts)
    return r, [H_pose, H_psi0, H_iron]


class FactorBatches:
    """The batchable custom factors of one graph, each recorded with its position in the graph.

    Add factors through the family methods (they add the per-factor ``CustomFactor`` to the
    graph and return its index); hand the object to ``mario_fg.solver.levenberg_marquardt``.
    Arguments are those of the factor constructors of the same name (``factors``).
    """

    def __init__(self) -> None:
        self._families = {
            "displacement": _Family("displacement", (POSE, POSE), _displacement, 3),
            "body_velocity": _Family("body_velocity", (POSE, VECTOR), _pose_velocity(body_velocity_residual), 3),
            "heading_velocity": _Family("heading_velocity", (POSE, VECTOR), _pose_velocity(heading_velocity_residual), 3),
            "mag_yaw": _Family("mag_yaw", (POSE, DOUBLE), _mag_yaw, 1),
            "mag_field_heading": _Family("mag_field_heading", (POSE, DOUBLE, VECTOR), _mag_field, 1),
            "mag_heading": _Family("mag_heading", (ROT3,), _mag_heading, 1),
        }

        self._scalar_noise: dict[tuple, tuple[gtsam.noiseModel.Base, np.ndarray]] = {}

    def _shared_noise(self, sigma: float, robust: RobustKernel, robust_k: float | None) -> tuple[gtsam.noiseModel.Base, np.ndarray]:
        """One (model, sqrt information) per 1-D sigma and kernel (gtsam noise models are immutable)."""
        spec = (float(sigma), robust if robust is None or isinstance(robust, str) else id(robust), robust_k)
        if spec not in self._scalar_noise:
            model = robustify(sigmas_noise(sigma, 1), robust, robust_k)
            base = model.noise() if isinstance(model, gtsam.noiseModel.Robust) else model
            self._scalar_noise[spec] = (model, np.asarray(base.R(), dtype=np.float64))
        return self._scalar_noise[spec]

    def _record(
        self,
        family: str,
        graph: gtsam.NonlinearFactorGraph,
        factor,
        keys,
        meas,
        consts,
        robust,
        robust_k,
        sqrt_info: np.ndarray | None = None,
        remake: Callable[[float], gtsam.NonlinearFactor] | None = None,
    ) -> int:
        fam = self._families[family]
        if sqrt_info is None:
            model = factor.noiseModel()
            base = model.noise() if isinstance(model, gtsam.noiseModel.Robust) else model
            sqrt_info = np.asarray(base.R(), dtype=np.float64)
        index = graph.size()
        graph.add(factor)
        fam.indices.append(index)
        fam.keys.append(tuple(int(k) for k in keys))
        fam.meas.append(meas)
        fam.consts.append(consts)
        fam.sqrt_info.append(sqrt_info)
        fam.kernels.append(_kernel(robust, robust_k))
        fam.remake.append(remake)
        return index

    def displacement(self, graph, pose_i_key: int, pose_j_key: int, d_hat, cov, robust: RobustKernel = None, robust_k=None) -> int:
        """``factors.displacement_factor`` (m, heading frame H_i), added to ``graph``; returns its index."""
        factor = displacement_factor(pose_i_key, pose_j_key, d_hat, cov, robust, robust_k)
        return self._record(
            "displacement", graph, factor, (pose_i_key, pose_j_key), np.array(d_hat, float).reshape(3), None, robust, robust_k
        )

    def body_velocity(self, graph, pose_key: int, vel_key: int, v_hat_B, cov, robust: RobustKernel = None, robust_k=None) -> int:
        """``factors.body_velocity_factor`` (m/s, body frame), added to ``graph``; returns its index."""
        factor = body_velocity_factor(pose_key, vel_key, v_hat_B, cov, robust, robust_k)
        return self._record(
            "body_velocity", graph, factor, (pose_key, vel_key), np.array(v_hat_B, float).reshape(3), None, robust, robust_k
        )

    def heading_velocity(self, graph, pose_key: int, vel_key: int, v_hat_H, cov, robust: RobustKernel = None, robust_k=None) -> int:
        """``factors.heading_velocity_factor`` (m/s, heading frame), added to ``graph``; returns its index."""
        factor = heading_velocity_factor(pose_key, vel_key, v_hat_H, cov, robust, robust_k)
        return self._record(
            "heading_velocity", graph, factor, (pose_key, vel_key), np.array(v_hat_H, float).reshape(3), None, robust, robust_k
        )

    def mag_yaw(
        self, graph, pose_key: int, psi0_key: int, psi_meas: float, sigma: float, robust: RobustKernel = None, robust_k=None
    ) -> int:
        """``factors.mag_yaw_factor`` (rad), added to ``graph``; returns its index."""
        remake = partial(mag_yaw_factor, pose_key, psi0_key, psi_meas, robust=robust, robust_k=robust_k)
        factor = remake(sigma)
        return self._record("mag_yaw", graph, factor, (pose_key, psi0_key), float(psi_meas), None, robust, robust_k, remake=remake)

    def mag_field_heading(
        self, graph, pose_key: int, psi0_key: int, hard_iron_key: int, m_S, R_B_S, sigma: float, robust: RobustKernel = None, robust_k=None
    ) -> int:
        """``factors.mag_field.mag_field_heading_factor`` (raw field uT, rad), added to ``graph``; returns its index."""
        meas, consts = np.array(m_S, float).reshape(3), np.array(R_B_S, float).reshape(3, 3)

        def remake(s: float) -> gtsam.NonlinearFactor:  # one shared model per sigma: thousands of samples, few sigmas
            return mag_field_heading_factor(pose_key, psi0_key, hard_iron_key, meas, consts, self._shared_noise(s, robust, robust_k)[0])

        keys = (pose_key, psi0_key, hard_iron_key)
        sqrt_info = self._shared_noise(sigma, robust, robust_k)[1]
        return self._record("mag_field_heading", graph, remake(sigma), keys, meas, consts, robust, robust_k, sqrt_info, remake=remake)

    def mag_heading(self, graph, key: int, m_B, sigma: float, robust: RobustKernel = None, robust_k=None) -> int:
        """``factors.orientation.mag_heading_factor`` on a Rot3 (rad), noise ``sigma`` and kernel; returns its index."""
        model, sqrt_info = self._shared_noise(sigma, robust, robust_k)
        factor = mag_heading_factor(key, m_B, model)
        return self._record("mag_heading", graph, factor, (key,), np.array(m_B, float).reshape(3), None, robust, robust_k, sqrt_info)

    def rows(self, family: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A family's recorded rows: keys (K, n_keys) uint64, measurements (K, m), m their size (3
        for vectors and magnetometer fields, 1 for scalars), and square-root information (K, dim,
        dim) of the residual's dimension, in the order they were added (kernels left out)."""
        fam = self._families[family]
        keys = np.array(fam.keys, dtype=np.uint64).reshape(-1, len(fam.kinds))
        meas = np.array(fam.meas, dtype=np.float64).reshape(len(keys), -1) if fam.meas else np.zeros((0, fam.dim))
        return keys, meas, np.array(fam.sqrt_info, dtype=np.float64).reshape(-1, fam.dim, fam.dim)

    def set_sigmas(self, family: str, graph: gtsam.NonlinearFactorGraph, sigmas: np.ndarray) -> None:
        """Give every row of a scalar-sigma family (``mag_yaw``, ``mag_field_heading``) a new sigma,
        ``sigmas`` (K,) in the order of :meth:`rows`; the per-factor copies in ``graph`` are
        replaced by factors with the same sigma, so both stay one model."""
        fam = self._families[family]
        sigmas = np.asarray(sigmas, dtype=np.float64).reshape(-1)
        if len(sigmas) != len(fam.indices):
            raise ValueError(f"{family}: {len(sigmas)} sigmas for {len(fam.indices)} rows")
        if len(sigmas) and not (np.all(np.isfinite(sigmas)) and sigmas.min() > 0.0):
            raise ValueError(f"{family}: sigmas must be positive and finite")
        if any(remake is None for remake in fam.remake):
            raise ValueError(f"{family} rows have no scalar sigma to set")
        for row, (index, remake) in enumerate(zip(fam.indices, fam.remake)):
            graph.replace(index, remake(float(sigmas[row])))
            fam.sqrt_info[row] = np.array([[1.0 / sigmas[row]]])

    def family_indices(self, family: str) -> list[int]:
        """Positions in the graph of one family's recorded factors."""
        return list(self._families[family].indices)

    @property
    def indices(self) -> list[int]:
        """Positions in the graph of every recorded factor."""
        return [i for fam in self._families.values() for i in fam.indices]

    def __len__(self) -> int:
        return sum(len(fam.indices) for fam in self._families.values())

    def restrict(self, indices: Sequence[int]) -> FactorBatches:
        """The rows of a sub-graph made of the graph's factors ``indices`` in that order (positions renumbered)."""
        position = {int(i): n for n, i in enumerate(indices)}
        out = FactorBatches()
        for name, fam in self._families.items():
            sub = out._families[name]
            for row, index in enumerate(fam.indices):
                if index in position:
                    sub.indices.append(position[index])
                    for attr in ("keys", "meas", "consts", "sqrt_info", "kernels", "remake"):
                        getattr(sub, attr).append(getattr(fam, attr)[row])
        return out

    def bind(self, values: gtsam.Values) -> BoundBatches:
        """An evaluator for Values with the keys of ``values`` (the key layout is resolved once)."""
        layout = _Layout(values)
        return BoundBatches([_BoundFamily(fam, layout) for fam in self._families.values() if fam.indices])


class _Layout:
    """Row of each key in the arrays extracted from Values with a fixed key set."""

    def __init__(self, values: gtsam.Values) -> None:
        self.values = values
        self.pose_keys = np.array(gtsam.utilities.allPose3s(values).keys(), dtype=np.uint64)
        keys = np.array(values.keys(), dtype=np.uint64)
        self.chars = keys >> np.uint64(_KEY_CHAR_SHIFT)
        self.keys = keys

    def pose_rows(self, keys: np.ndarray) -> np.ndarray:
        rows = np.searchsorted(self.pose_keys, keys)
        if np.any(rows >= len(self.pose_keys)) or np.any(self.pose_keys[np.minimum(rows, len(self.pose_keys) - 1)] != keys):
            raise KeyError("a batched factor refers to a Pose3 key missing from the values")
        return rows

    def vector_rows(self, keys: np.ndarray, values: gtsam.Values) -> tuple[str | None, object]:
        """(letter, rows in ``extractVectors(values, letter)``) when every key of that letter holds
        a Vector (symbol keys such as v_k), else (None, (unique keys, inverse)) for one call per key."""
        missing = ~np.isin(keys, self.keys)
        if missing.any():
            raise KeyError("a batched factor refers to a Vector key missing from the values")
        chars = np.unique(keys >> np.uint64(_KEY_CHAR_SHIFT))
        if len(chars) == 1:
            same = np.sort(self.keys[self.chars == chars[0]])
            char = chr(int(chars[0]))
            if gtsam.utilities.extractVectors(values, char).shape[0] == len(same):
                return char, np.searchsorted(same, keys)
        unique, rows = np.unique(keys, return_inverse=True)
        return None, ([int(k) for k in unique], rows)


class _States:
    """Arrays of one gtsam.Values, extracted once and shared by all families."""

    def __init__(self, values: gtsam.Values) -> None:
        self.values = values
        self._poses: tuple[np.ndarray, np.ndarray] | None = None
        self._rotations: dict[tuple[int, ...], np.ndarray] = {}
        self._vectors: dict[str, np.ndarray] = {}

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        if self._poses is None:
            P = gtsam.utilities.extractPose3(self.values)
            self._poses = (P[:, :9].reshape(-1, 3, 3), P[:, 9:])
        return self._poses

    def rotations(self, keys: tuple[int, ...]) -> np.ndarray:
        """R (n, 3, 3) of Rot3 ``keys`` (no bulk extraction in gtsam's Python API: one call per key)."""
        if keys not in self._rotations:
            self._rotations[keys] = np.array([self.values.atRot3(k).matrix() for k in keys])
        return self._rotations[keys]

    def vectors(self, char: str | None, lookup) -> np.ndarray:
        """Vector states: rows of ``extractVectors`` for a letter, or one call per key (``char`` None)."""
        if char is None:
            unique, rows = lookup
            return np.array([self.values.atVector(k) for k in unique])[rows]
        if char not in self._vectors:
            self._vectors[char] = gtsam.utilities.extractVectors(self.values, char)
        return self._vectors[char][lookup]


class _BoundFamily:
    """A family's rows as arrays, sorted so that rows with the same keys are contiguous."""

    def __init__(self, fam: _Family, layout: _Layout) -> None:
        order = sorted(range(len(fam.keys)), key=lambda r: fam.keys[r])
        self.fam = fam
        self.keys = np.array([fam.keys[r] for r in order], dtype=np.uint64)
        self.meas = np.array([fam.meas[r] for r in order], dtype=np.float64)
        self.consts = np.array([fam.consts[r] for r in order]) if fam.consts[0] is not None else None
        self.sqrt_info = np.array([fam.sqrt_info[r] for r in order])
        kernels = [fam.kernels[r] for r in order]
        self.kernel_groups = [(k, np.array([i for i, kk in enumerate(kernels) if kk is k or kk == k])) for k in _unique(kernels)]
        self.lookups: list[tuple[str, object]] = []
        for col, kind in enumerate(fam.kinds):
            keys = self.keys[:, col]
            if kind == POSE:
                self.lookups.append((POSE, layout.pose_rows(keys)))
            elif kind == ROT3:
                unique, rows = np.unique(keys, return_inverse=True)
                self.lookups.append((ROT3, (tuple(int(k) for k in unique), rows)))
            elif kind == VECTOR:
                self.lookups.append((VECTOR, layout.vector_rows(keys, layout.values)))
            else:
                unique, rows = np.unique(keys, return_inverse=True)
                self.lookups.append((DOUBLE, ([int(k) for k in unique], rows)))
        change = np.flatnonzero(np.any(self.keys[1:] != self.keys[:-1], axis=1)) + 1
        starts, ends = np.r_[0, change], np.r_[change, len(self.keys)]
        self.group_keys = [tuple(int(k) for k in self.keys[a]) for a in starts]
        single = bool(np.all(ends - starts == 1))
        self.slices = None if single else [slice(lo * fam.dim, hi * fam.dim) for lo, hi in zip(starts, ends)]
        units: dict[int, gtsam.noiseModel.Base] = {}
        self.models = [units.setdefault(int(n) * fam.dim, gtsam.noiseModel.Unit.Create(int(n) * fam.dim)) for n in ends - starts]

    def _whitened(self, states: _States, jacobians: bool) -> tuple[np.ndarray, list[np.ndarray] | None, np.ndarray, np.ndarray]:
        """Whitened residuals e (m, d), whitened Jacobians, robust weights and losses per row."""
        args = []
        for kind, lookup in self.lookups:
            if kind == POSE:
                R, p = states.poses()
                args.append((R[lookup], p[lookup]))
            elif kind == ROT3:
                unique, rows = lookup
                args.append(states.rotations(unique)[rows])
            elif kind == VECTOR:
                char, rows = lookup
                args.append(states.vectors(char, rows))
            else:
                unique, rows = lookup
                args.append(np.array([states.values.atDouble(k) for k in unique])[rows])
        r, H = self.fam.residual(args, self.meas, self.consts)
        r = r.reshape(len(self.keys), self.fam.dim)
        e = np.einsum("mij,mj->mi", self.sqrt_info, r)
        norm = np.linalg.norm(e, axis=1)
        w = np.empty(len(e))
        loss = np.empty(len(e))
        for kernel, rows in self.kernel_groups:
            w[rows], loss[rows] = _weight_and_loss(kernel, norm[rows])
        A = None
        if jacobians:
            A = [self.sqrt_info @ h.reshape(len(self.keys), self.fam.dim, -1) for h in H]
        return e, A, w, loss

    def error(self, states: _States) -> float:
        return float(np.sum(self._whitened(states, False)[3]))

    def linearize(self, states: _States, out: gtsam.GaussianFactorGraph) -> None:
        e, A, w, _ = self._whitened(states, True)
        s = np.sqrt(w)[:, None]
        if self.slices is None:  # one row per group: iterating a 3-D array yields its 2-D blocks
            rhs = list(-(e * s))
            blocks = [list(a * s[:, :, None]) for a in A]
        else:
            flat = -(e * s).reshape(-1)
            rhs = [flat[sl] for sl in self.slices]
            blocks = []
            for a in A:
                flat = (a * s[:, :, None]).reshape(-1, a.shape[2])
                blocks.append([flat[sl] for sl in self.slices])
        push, jacobian = out.push_back, gtsam.JacobianFactor
        if len(blocks) == 1:
            for (k1,), a1, b, model in zip(self.group_keys, blocks[0], rhs, self.models):
                push(jacobian(k1, a1, b, model))
        elif len(blocks) == 2:
            for (k1, k2), a1, a2, b, model in zip(self.group_keys, blocks[0], blocks[1], rhs, self.models):
                push(jacobian(k1, a1, k2, a2, b, model))
        else:
            for (k1, k2, k3), a1, a2, a3, b, model in zip(self.group_keys, *blocks, rhs, self.models):
                push(jacobian(k1, a1, k2, a2, k3, a3, b, model))


def _unique(items: list) -> list:
    out: list = []
    for x in items:
        if not any(x is y or x == y for y in out):
            out.append(x)
    return out


class BoundBatches:
    """Error and linearisation of every recorded family at Values with the bound key layout."""

    def __init__(self, families: list[_BoundFamily]) -> None:
        self._families = families
        self._last: _States | None = None

    def _states(self, values: gtsam.Values) -> _States:
        """The arrays of ``values``, reused when the same object comes again (the LM loop checks a
        trial's error, then linearises at it once accepted)."""
        if self._last is None or self._last.values is not values:
            self._last = _States(values)
        return self._last

    def error(self, values: gtsam.Values) -> float:
        """Sum of the recorded factors' errors (gtsam's ``NonlinearFactor.error`` of each)."""
        states = self._states(values)
        return sum(fam.error(states) for fam in self._families)

    def linearize(self, values: gtsam.Values, out: gtsam.GaussianFactorGraph) -> None:
        """Append the recorded factors' linearisation at ``values`` to ``out``."""
        states = self._states(values)
        for fam in self._families:
            fam.linearize(states, out)
