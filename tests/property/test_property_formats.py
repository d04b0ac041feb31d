"""Property tests of the file formats: round trips on random content, and on adversarial
bytes or arrays the loaders either succeed or raise :class:`InputError`, nothing else."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mario_fg.data.h5format import load_recording, save_recording
from mario_fg.data.recording import BaroStream, ImuNoise, ImuStream, MagStream, Recording
from mario_fg.data.trajectory import Trajectory, read_csv, read_trajectory, write_csv, write_tum
from mario_fg.data.validation import validate_recording
from mario_fg.errors import InputError

SETTINGS = settings(max_examples=15, derandomize=True, database=None, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _imu(rng: np.random.Generator, name: str, n: int, t0: float) -> ImuStream:
    t = t0 + np.cumsum(rng.uniform(5e-4, 2e-3, n))
    accel = np.array([0.0, 9.81, 0.0]) + rng.normal(0, 1.0, (n, 3))
    T = np.eye(4)
    T[:3, 3] = rng.normal(0, 0.05, 3)
    noise = ImuNoise(*rng.uniform(1e-5, 1e-2, 4)) if rng.random() < 0.5 else None
    temp = rng.uniform(10, 40, n) if rng.random() < 0.5 else None
    return ImuStream(name, t, rng.normal(0, 0.5, (n, 3)), accel, T_B_S=T, noise=noise, temperature=temp)


def random_recording(seed: int, n: int, optional: tuple[bool, bool, bool]) -> Recording:
    """A valid recording with random values: primary IMU, and imu2 / mag / baro as flagged."""
    rng = np.random.default_rng(seed)
    t0 = float(rng.uniform(-5, 5))
    rec = Recording(imu=_imu(rng, "imu-right", n, t0), start_ns=int(rng.integers(0, 2**62)), metadata={"seed": seed, "note": "ü"})
    if optional[0]:
        rec.imu2 = _imu(rng, "imu-left", n + 3, t0)
    if optional[1]:
        tm = t0 + np.cumsum(rng.uniform(0.05, 0.2, n // 4 + 2))
        rec.mag = MagStream("mag0", tm, rng.normal(0, 30, (len(tm), 3)) + 40, noise_std=float(rng.uniform(0.1, 1)))
    if optional[2]:
        tb = t0 + np.cumsum(rng.uniform(0.01, 0.05, n // 2 + 2))
        rec.baro = BaroStream("baro0", tb, rng.uniform(90_000, 102_000, len(tb)), temperature=rng.uniform(0, 30, len(tb)))
    return rec


recordings = st.builds(
    random_recording, st.integers(0, 2**31), st.integers(8, 300), st.tuples(st.booleans(), st.booleans(), st.booleans())
)


def _same_stream(a, b) -> None:
    assert type(a) is type(b) and a.name == b.name
    assert np.max(np.abs(a.t - b.t)) <= 1e-9  # times are stored as integer nanoseconds
    for key in ("gyro", "accel", "field", "pressure", "temperature", "T_B_S"):
        x, y = getattr(a, key, None), getattr(b, key, None)
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert getattr(a, "noise", None) == getattr(b, "noise", None)


@pytest.mark.filterwarnings("ignore::UserWarning")  # random streams have gaps and offsets
@SETTINGS
@given(rec=recordings)
def test_hdf5_round_trip(tmp_path, rec):
    path = tmp_path / "rec.h5"
    save_recording(rec, path)
    back = load_recording(path)
    assert back.start_ns == rec.start_ns and back.metadata == rec.metadata
    assert rec.streams().keys() == back.streams().keys()
    for role, s in rec.streams().items():
        _same_stream(s, back.streams()[role])


@st.composite
def trajectories(draw, with_velocity: bool = False) -> Trajectory:
    n = draw(st.integers(1, 80))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    t = float(rng.uniform(-1e3, 1e6)) + np.cumsum(rng.uniform(1e-3, 10.0, n))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.uniform(-50, 50, (n, 3)) if with_velocity else None
    return Trajectory(t=t, p=rng.uniform(-1e4, 1e4, (n, 3)), q=q, v=v)


@SETTINGS
@given(traj=trajectories())
def test_tum_round_trip(tmp_path, traj):
    write_tum(tmp_path / "a.tum", traj)
    back = read_trajectory(tmp_path / "a.tum")
    np.testing.assert_allclose(back.t, traj.t, rtol=0, atol=1e-9 * max(1.0, np.abs(traj.t).max() * 1e-6))
    np.testing.assert_allclose(back.p, traj.p, rtol=0, atol=1e-8)
    np.testing.assert_allclose(back.q, traj.q, rtol=0, atol=1e-9)
    assert back.v is None


@SETTINGS
@given(traj=trajectories(with_velocity=True))
def test_csv_round_trip(tmp_path, traj):
    write_csv(tmp_path / "a.csv", traj)
    back = read_csv(tmp_path / "a.csv")
    for key in ("t", "p", "q", "v"):
        np.testing.assert_allclose(getattr(back, key), getattr(traj, key), rtol=0, atol=1e-6)


def _only_input_errors(load, path) -> None:
    try:
        load(path)
    except InputError as exc:
        assert "\n" not in str(exc)


@SETTINGS
@given(data=st.binary(max_size=2000), suffix=st.sampled_from([".h5", ".tum", ".csv", ".txt"]))
def test_arbitrary_bytes_give_input_error_or_a_trajectory(tmp_path, data, suffix):
    path = tmp_path / f"x{suffix}"
    path.write_bytes(data)
    _only_input_errors(load_recording if suffix == ".h5" else read_trajectory, path)


@SETTINGS
@given(
    lines=st.lists(
        st.lists(st.sampled_from(["0", "1", "-1", "1e400", "nan", "inf", "0.5", "x", "", "1,2", "1e-320", "7"]), max_size=10),
        max_size=12,
    ),
    header=st.booleans(),
)
def test_adversarial_text_tables(tmp_path, lines, header):
    body = "\n".join(" ".join(row) for row in lines)
    (tmp_path / "a.tum").write_text(body)
    _only_input_errors(read_trajectory, tmp_path / "a.tum")
    csv = ("t,px,py,pz,qw,qx,qy,qz\n" if header else "") + "\n".join(",".join(row) for row in lines)
    (tmp_path / "a.csv").write_text(csv)
    _only_input_errors(read_trajectory, tmp_path / "a.csv")


BAD_VALUES = (np.nan, np.inf, -np.inf, 0.0, 1e300, -1e300)


@st.composite
def corrupted(draw) -> Recording:
    """A valid recording with one array of one stream corrupted (values, length, order or shape)."""
    rec = random_recording(draw(st.integers(0, 2**31)), draw(st.integers(8, 60)), (True, True, True))
    rec = copy.deepcopy(rec)
    role = draw(st.sampled_from(["imu", "imu2", "mag", "baro"]))
    s = getattr(rec, role)
    key = draw(st.sampled_from([k for k in ("t", "gyro", "accel", "field", "pressure", "temperature", "T_B_S") if getattr(s, k, None) is not None]))
    x = np.array(getattr(s, key), dtype=np.float64)
    how = draw(st.sampled_from(["value", "truncate", "shuffle", "reshape", "scale"]))
    if how == "value":
        x.reshape(-1)[draw(st.integers(0, x.size - 1))] = draw(st.sampled_from(BAD_VALUES))
    elif how == "truncate":
        x = x[: draw(st.integers(0, max(len(x) - 1, 0)))]
    elif how == "shuffle":
        x = x[np.random.default_rng(0).permutation(len(x))]
    elif how == "reshape":
        x = x.reshape(-1)
    else:
        x = x * draw(st.sampled_from([1e-6, 1e-3, 1e-2, 57.3, 100.0, 1e3]))
    setattr(s, key, x)
    return rec


@pytest.mark.filterwarnings("ignore::UserWarning")  # a corrupted auxiliary stream is left out with a warning
@SETTINGS
@given(rec=corrupted())
def test_validation_raises_only_input_errors(rec):
    try:
        validate_recording(rec, "mem", warn=False)
    except InputError as exc:
        assert str(exc).startswith("mem: stream '") and "\n" not in str(exc)


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::RuntimeWarning")  # degraded input warns
@SETTINGS
@given(rec=corrupted())
def test_corrupt_files_load_or_raise_input_errors(tmp_path, rec):
    path = tmp_path / "rec.h5"
    try:
        save_recording(rec, path)
    except (ValueError, TypeError):
        return  # not writable as a recording at all (e.g. ragged arrays): nothing to load
    _only_input_errors(load_recording, path)
