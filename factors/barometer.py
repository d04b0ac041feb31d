"""Barometric altitude factor on (Pose3 X_W_B, Double b): GTSAM's ``BarometricFactor``, wrapped.

Residual (m), checked numerically against gtsam 4.3.0:  r = z + b - h_meas,
with z the world altitude of the body origin (W is Z up), h_meas the barometric altitude and
b the barometer's altitude bias: h_meas = z + b (b > 0: the barometer reads too high). b
drifts with the weather and HVAC; chain it with ``factors.scalar.random_walk_factor``.

``BarometricFactor`` takes pressure in **kPa** and converts it internally with its own
(NASA troposphere) formula; passing Pa is silently wrong (101325 "kPa" -> -120 km). These
wrappers take metres or Pa. ``baro_altitude_factor`` encodes h_meas with the exact inverse of
GTSAM's formula, so the factor's residual is in the caller's metres (round trip < 1e-9 m).
``baro_pressure_factor`` converts Pa with the ISA formula used by the preprocessing
(differs from GTSAM's formula by 6.3 m at sea level, 7.7 m at 1 km, 0.1-0.15 % in slope).
"""

from __future__ import annotations

import gtsam
import numpy as np

from factors.noise import RobustKernel, robustify, sigmas_noise

ISA_P0_PA = 101325.0
ISA_T0_K = 288.15
ISA_LAPSE_K_PER_M = 0.0065
ISA_R_J_PER_KG_K = 287.05
ISA_G0 = 9.80665

MAX_ABS_ALTITUDE_M = 1.0e4
"""Altitudes outside +-10 km are rejected as a unit error."""
PRESSURE_RANGE_PA = (2.0e4, 1.2e5)
"""Pressures outside this range are rejected as a unit error (e.g. kPa or hPa passed as Pa)."""


def isa_altitude_from_pressure(pressure_pa: np.ndarray | float) -> np.ndarray:
    """ISA altitude (m): h = (T0/L) (1 - (p/P0)^(R L / g0)), p in Pa."""
    p = np.asarray(pressure_pa, dtype=np.float64)
    exponent = ISA_R_J_PER_KG_K * ISA_LAPSE_K_PER_M / ISA_G0
    return (ISA_T0_K / ISA_LAPSE_K_PER_M) * (1.0 - (p / ISA_P0_PA) ** exponent)


def gtsam_kpa_from_altitude(altitude_m: np.ndarray | float) -> np.ndarray:
    """Pressure (kPa) that ``BarometricFactor`` maps back to ``altitude_m`` (its ``baroOut``)."""
    h = np.asarray(altitude_m, dtype=np.float64)
    return 101.29 * (((15.04 - 0.00649 * h) + 273.1) / 288.08) ** 5.256


def baro_altitude_factor(
    pose_key: int,
    bias_key: int,
    altitude_m: float,
    sigma_m: float,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """Built-in ``BarometricFactor`` from a barometric altitude in metres.

    Residual z + b - altitude_m (m); ``sigma_m``: altitude noise (m); ``robust``: optional
    kernel (see ``factors.noise.robustify``). Raises ValueError for |altitude_m| > 10 km.
    """
    altitude_m = float(altitude_m)
    if not np.isfinite(altitude_m) or abs(altitude_m) > MAX_ABS_ALTITUDE_M:
        raise ValueError(f"altitude {altitude_m} m is implausible (units?)")
    model = robustify(sigmas_noise(sigma_m, 1), robust, robust_k)
    return gtsam.BarometricFactor(pose_key, bias_key, float(gtsam_kpa_from_altitude(altitude_m)), model)


def baro_pressure_factor(
    pose_key: int,
    bias_key: int,
    pressure_pa: float,
    sigma_m: float,
    robust: RobustKernel = None,
    robust_k: float | None = None,
) -> gtsam.NonlinearFactor:
    """``baro_altitude_factor`` for a pressure in Pa, converted with the ISA formula.

    Raises ValueError for pressures outside 20-120 kPa (a kPa or hPa value passed as Pa).
    """
    pressure_pa = float(pressure_pa)
    lo, hi = PRESSURE_RANGE_PA
    if not lo <= pressure_pa <= hi:
        raise ValueError(f"pressure {pressure_pa} Pa outside [{lo}, {hi}] Pa (units?)")
    return baro_altitude_factor(pose_key, bias_key, float(isa_altitude_from_pressure(pressure_pa)), sigma_m, robust, robust_k)
