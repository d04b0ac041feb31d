"""Noise-model construction shared by the factor constructors.

Sigmas are in the residual's unit (m, m/s, rad); covariances in its unit squared. A robust
kernel's threshold ``k`` is in whitened units (multiples of sigma).
"""

from __future__ import annotations

from functools import lru_cache

import gtsam
import numpy as np

RobustKernel = str | gtsam.noiseModel.mEstimator.Base | None
"""``None`` (plain Gaussian), ``"huber"``, ``"cauchy"``, or any gtsam mEstimator."""

DEFAULT_ROBUST_K: dict[str, float] = {"huber": 1.345, "cauchy": 2.3849}
"""Thresholds giving 95 % asymptotic efficiency under Gaussian noise (whitened units)."""


def sigmas_noise(sigmas: float | np.ndarray, dim: int) -> gtsam.noiseModel.Base:
    """Diagonal model from a scalar sigma (isotropic) or ``dim`` sigmas; all must be > 0.

    Isotropic models are shared per (dim, sigma) (gtsam noise models are immutable): a graph
    builds thousands of equal baro, random-walk and zero-velocity models."""
    if np.ndim(sigmas) == 0:
        return _isotropic(dim, float(sigmas))
    s = np.broadcast_to(np.asarray(sigmas, dtype=np.float64), (dim,)).copy()
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise ValueError(f"sigmas must be finite and > 0, got {s}")
    if np.all(s == s[0]):
        return _isotropic(dim, float(s[0]))
    return gtsam.noiseModel.Diagonal.Sigmas(s)


@lru_cache(maxsize=4096)
def _isotropic(dim: int, sigma: float) -> gtsam.noiseModel.Base:
    if not (np.isfinite(sigma) and sigma > 0.0):
        raise ValueError(f"sigmas must be finite and > 0, got {sigma}")
    return gtsam.noiseModel.Isotropic.Sigma(dim, sigma)


def covariance_noise(cov: np.ndarray, dim: int) -> gtsam.noiseModel.Base:
    """Gaussian model from ``dim`` variances (diagonal) or a (dim, dim) covariance (diagonal when its
    off-diagonal entries are zero).

    A full covariance must be symmetric (to 1e-6 relative) and positive definite (Cholesky);
    it is symmetrised before use.
    """
    cov = np.asarray(cov, dtype=np.float64)
    matrix = cov.shape == (dim, dim)
    if cov.shape == (dim,) or matrix and not np.any(cov[~np.eye(dim, dtype=bool)]):
        # a diagonal matrix whitens as its variances, without a Gaussian model's checks and Cholesky (0.1 ms a factor)
        variances = np.diagonal(cov) if matrix else cov
        if not np.all(np.isfinite(variances)) or np.any(variances <= 0.0):
            raise ValueError("covariance must be finite and positive definite" if matrix else f"variances must be finite and > 0, got {cov}")
        return gtsam.noiseModel.Diagonal.Variances(variances)
    if cov.shape != (dim, dim):
        raise ValueError(f"covariance must have shape ({dim},) or ({dim}, {dim}), got {cov.shape}")
    if not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T, rtol=1e-6, atol=1e-12 * float(np.max(np.abs(cov)))):
        raise ValueError("covariance must be finite and symmetric")
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError as exc:
        raise ValueError("covariance must be positive definite") from exc
    return gtsam.noiseModel.Gaussian.Covariance(0.5 * (cov + cov.T))


def robustify(model: gtsam.noiseModel.Base, robust: RobustKernel, k: float | None = None) -> gtsam.noiseModel.Base:
    """Wrap ``model`` in ``gtsam.noiseModel.Robust`` with the given kernel (no-op for None).

    ``k`` (whitened units) defaults to ``DEFAULT_ROBUST_K`` and is ignored when ``robust`` is
    already an mEstimator instance.
    """
    if robust is None:
        return model
    if isinstance(robust, str):
        name = robust.lower()
        if name not in DEFAULT_ROBUST_K:
            raise ValueError(f"unknown robust kernel {robust!r}; use one of {sorted(DEFAULT_ROBUST_K)}")
        k = DEFAULT_ROBUST_K[name] if k is None else float(k)
        if k <= 0.0:
            raise ValueError(f"robust threshold k must be > 0, got {k}")
        estimator = {"huber": gtsam.noiseModel.mEstimator.Huber, "cauchy": gtsam.noiseModel.mEstimator.Cauchy}[name]
        robust = estimator.Create(k)
    return gtsam.noiseModel.Robust.Create(robust, model)
