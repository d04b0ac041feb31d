"""Aria Gen1 glasses geometry: sensor extrinsics T_B_S in the CPF body frame B.

Sources (real calibrations in ``../shared/data/aria``, numbers hard-coded here):

* ``T_Device_CPF``: factory calibration of ``gen1_aea_recording/recording.vrs`` read once
  with projectaria-tools 2.3.0, ``device_calibration.get_transform_device_cpf()``. The
  Aria *device* frame is the left SLAM camera.
* ``T_Device_Imu`` for ``imu-left`` and ``imu-right``: first record of
  ``gen1_mps_sample/online_calibration.jsonl`` (``T_Device_Imu``: Translation in m and
  UnitQuaternion ``[w, [x, y, z]]``).
* The magnetometer and barometer have no extrinsic in the Aria calibration (only
  rectification/offset). We assume ``mag0`` is co-located and aligned with ``imu-left``
  and the barometer sits at the device origin; only the barometer's height matters.

``T_B_S = inv(T_Device_CPF) @ T_Device_S`` maps points in sensor S to the CPF.
"""

from __future__ import annotations

import numpy as np

from mario_fg.geometry import rotation_from_wxyz

T_DEVICE_CPF = np.array(
    [
        [-0.031860137254, -0.998629532062, -0.041520950703, 0.004952958465],
        [0.793353401072, 0.000000001748, -0.608761349798, -0.049148368171],
        [0.607927061959, -0.052336007615, 0.792266135616, -0.049185461364],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

_ONLINE_T_DEVICE_IMU = {
    "imu-left": (
        [0.000434745174585, -0.000040392180138, -0.006413394314579],
        [0.023948255122171, -0.701422965925179, -0.71141490939221, 0.036347360891833],
    ),
    "imu-right": (
        [0.006281178386323, -0.101358864672868, -0.086692043381047],
        [0.625907968044433, -0.773148582578658, -0.082871753071888, 0.060106217131764],
    ),
}


def _orthonormalise(T: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(T[:3, :3])
    out = T.copy()
    out[:3, :3] = U @ Vt
    return out


def t_device_imu(label: str) -> np.ndarray:
    """T_Device_Imu (4x4) of ``imu-left`` or ``imu-right`` from the online calibration."""
    trans, q = _ONLINE_T_DEVICE_IMU[label]
    T = np.eye(4)
    T[:3, :3] = rotation_from_wxyz(np.asarray(q) / np.linalg.norm(q)).as_matrix()
    T[:3, 3] = trans
    return T


def t_cpf_device() -> np.ndarray:
    """T_CPF_Device (4x4) = inverse of the factory T_Device_CPF."""
    return np.linalg.inv(_orthonormalise(T_DEVICE_CPF))


def sensor_extrinsics() -> dict[str, np.ndarray]:
    """T_B_S (4x4) for ``imu-right``, ``imu-left``, ``mag0`` and ``baro0``."""
    T_cpf_dev = t_cpf_device()
    right = _orthonormalise(T_cpf_dev @ t_device_imu("imu-right"))
    left = _orthonormalise(T_cpf_dev @ t_device_imu("imu-left"))
    return {"imu-right": right, "imu-left": left, "mag0": left.copy(), "baro0": _orthonormalise(T_cpf_dev)}
