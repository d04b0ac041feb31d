"""mario-fg: camera-free head tracking from head-worn dual-IMU glasses.

MARIO (learned lower-body pose prior + mid-level sensor fusion) plugged into a GTSAM
factor graph with analytic IMU, barometer and magnetometer factors.
"""

__version__ = "0.1.0"
