"""Factors on scalar (Double) states: the barometer bias b (m) and the heading offset psi0 (rad)."""

from __future__ import annotations

import math

import gtsam

from factors.noise import sigmas_noise


def scalar_prior_factor(key: int, value: float, sigma: float) -> gtsam.NonlinearFactor:
    """Built-in ``PriorFactorDouble``: residual x - value, in the state's unit (m or rad)."""
    return gtsam.PriorFactorDouble(key, float(value), sigmas_noise(sigma, 1))


def random_walk_factor(key_i: int, key_j: int, sigma_rw: float, dt: float) -> gtsam.NonlinearFactor:
    """Built-in ``BetweenFactorDouble`` for a random walk x_j = x_i + n, n ~ N(0, sigma_rw^2 dt).

    ``sigma_rw``: random-walk density (unit/sqrt(s), e.g. m/sqrt(s) for b); ``dt`` > 0 in s.
    Residual (x_j - x_i) - 0. psi0 needs no wrapping here: it is a real number, and the
    magnetometer residual wraps.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt}")
    return gtsam.BetweenFactorDouble(key_i, key_j, 0.0, sigmas_noise(sigma_rw * math.sqrt(dt), 1))
