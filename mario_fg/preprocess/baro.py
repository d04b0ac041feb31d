"""Barometric altitude (ISA) and vertical velocity, as the paper and its official code.

h = (T0 / L) * (1 - (p / P0) ** (R * L / g0)), with P0 = 101325 Pa, T0 = 288.15 K,
L = 0.0065 K/m, R = 287.05 J/(kg K), g0 = 9.80665 m/s^2. Altitude is smoothed by a
centred moving average (1001 samples at 200 Hz, i.e. 5 s), differentiated, and the
vertical velocity smoothed again (101 samples, 0.5 s). The centred window is non-causal:
the offline (batch) setting of this project; a causal variant is ``causal=True``.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from factors.barometer import ISA_G0, ISA_LAPSE_K_PER_M, ISA_P0_PA, ISA_R_J_PER_KG_K, ISA_T0_K
from factors.barometer import isa_altitude_from_pressure as pressure_to_altitude

ISA_EXPONENT = ISA_R_J_PER_KG_K * ISA_LAPSE_K_PER_M / ISA_G0

__all__ = ["altitude_to_pressure", "baro_altitude_velocity", "moving_average", "pressure_to_altitude"]

ALTITUDE_WINDOW = 1001
VELOCITY_WINDOW = 101


def altitude_to_pressure(h_m: np.ndarray | float) -> np.ndarray:
    """Inverse of :func:`pressure_to_altitude`: ISA static pressure (Pa) at altitude ``h_m``."""
    h = np.asarray(h_m, dtype=np.float64)
    return ISA_P0_PA * (1.0 - h * ISA_LAPSE_K_PER_M / ISA_T0_K) ** (1.0 / ISA_EXPONENT)


def moving_average(x: np.ndarray, window: int, causal: bool = False) -> np.ndarray:
    """Moving average over ``window`` samples (edges padded with the nearest value).

    Centred by default; ``causal=True`` averages the current and the ``window - 1`` past samples.
    """
    if window < 1:
        raise ValueError("window must be >= 1")
    x = np.asarray(x, dtype=np.float64)
    if window == 1 or len(x) == 0:
        return x.copy()
    if not causal:
        return uniform_filter1d(x, size=window, mode="nearest", axis=0)
    padded = np.concatenate([np.full(window - 1, x[0]), x])
    c = np.cumsum(np.concatenate([[0.0], padded]))
    return (c[window:] - c[:-window]) / window


def baro_altitude_velocity(
    t: np.ndarray,
    pressure_pa: np.ndarray,
    altitude_window: int = ALTITUDE_WINDOW,
    velocity_window: int = VELOCITY_WINDOW,
    causal: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed altitude (m) and vertical velocity (m/s) from pressure sampled at times ``t`` (s).

    The windows are in samples; the defaults are the official code's at 200 Hz.
    """
    h = moving_average(pressure_to_altitude(pressure_pa), altitude_window, causal)
    v = moving_average(np.gradient(h, t), velocity_window, causal)
    return h, v
