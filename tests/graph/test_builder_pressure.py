"""The keyframe pressures of the graph builder: window means, and the interpolated value where a window has no sample."""

import numpy as np

from mario_fg.data.recording import BaroStream
from mario_fg.graph.builder import _keyframe_pressure


def test_keyframe_pressure_is_the_window_mean_or_the_interpolated_value():
    t = np.array([0.00, 0.02, 0.04, 0.06, 0.30, 0.32])
    pressure = 101325.0 + np.array([1.0, 2.0, 3.0, 4.0, 10.0, 20.0])
    baro = BaroStream(name="baro", t=t, pressure=pressure)
    kf = np.array([0.0, 0.1, 0.2, 0.3])
    p, has = _keyframe_pressure(baro, kf, 10.0)  # windows [t - 0.05, t + 0.05)
    np.testing.assert_allclose(p, 101325.0 + np.array([2.0, 4.0, np.interp(0.2, t, pressure) - 101325.0, 15.0]), atol=1e-9)
    np.testing.assert_array_equal(has, [True, True, False, True])
