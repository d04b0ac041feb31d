"""TUM and CSV trajectory files: round trip, evo compatibility, one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mario_fg.data.trajectory import Trajectory, read_csv, read_trajectory, read_tum, write_csv, write_trajectory, write_tum
from mario_fg.errors import InputError
from mario_fg.geometry import wxyz_from_rotation


def _traj(n=50, seed=0, velocity=False) -> Trajectory:
    rng = np.random.default_rng(seed)
    t = 1000.0 + np.arange(n) * 0.005
    q = wxyz_from_rotation(Rotation.random(n, random_state=seed))
    return Trajectory(t=t, p=rng.normal(0, 5, (n, 3)), q=q, v=rng.normal(0, 1, (n, 3)) if velocity else None)


@pytest.mark.parametrize("suffix", [".tum", ".txt", ".csv"])
def test_round_trip(tmp_path, suffix):
    traj = _traj(velocity=suffix == ".csv")
    path = tmp_path / f"est{suffix}"
    write_trajectory(path, traj)
    back = read_trajectory(path)
    np.testing.assert_allclose(back.t, traj.t, atol=1e-9)
    np.testing.assert_allclose(back.p, traj.p, atol=1e-9)
    np.testing.assert_allclose(back.q, traj.q, atol=1e-9)
    if suffix == ".csv":
        np.testing.assert_allclose(back.v, traj.v, atol=1e-9)


def test_tum_is_what_evo_reads(tmp_path):
    pytest.importorskip("evo")
    from evo.tools import file_interface

    traj = _traj()
    write_tum(tmp_path / "a.tum", traj)
    evo_traj = file_interface.read_tum_trajectory_file(str(tmp_path / "a.tum"))
    np.testing.assert_allclose(evo_traj.timestamps, traj.t, atol=1e-9)
    np.testing.assert_allclose(evo_traj.positions_xyz, traj.p, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(evo_traj.orientations_quat_wxyz * traj.q, axis=1)), 1.0, atol=1e-9)


def test_csv_columns_in_any_order(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("qw,qx,qy,qz,px,py,pz,t\n1,0,0,0,1,2,3,0.5\n1,0,0,0,4,5,6,0.6\n")
    traj = read_csv(path)
    np.testing.assert_allclose(traj.p, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_allclose(traj.t, [0.5, 0.6])
    assert traj.v is None


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("e.tum", "", "no poses in TUM file"),
        ("e.tum", "# only a comment\n", "no poses"),
        ("c.tum", "0 1 2 3 0 0 0 1\n1 1 2 3 0 0 1\n", "line 2: 7 columns, expected 8"),
        ("w.tum", "0 1 2 3 0 0 0\n", "need 8 columns"),
        ("n.tum", "0 1 2 3 0 0 0 1\nx 1 2 3 0 0 0 1\n", "line 2: not a number"),
        ("m.tum", "1 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n", "not strictly increasing at pose 1"),
        ("d.tum", "1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", "not strictly increasing"),
        ("f.tum", "0 nan 0 0 0 0 0 1\n", "positions contain NaN or Inf"),
        ("u.tum", "0 0 0 0 0 0 0 2\n", "not unit length"),
        ("h.csv", "t,px,py\n0,1,2\n", "CSV header lacks columns pz,qw,qx,qy,qz"),
        ("r.csv", "t,px,py,pz,qw,qx,qy,qz\n0,0,0,0,1,0,0\n", "rows have 7 columns, header has 8"),
        ("z.csv", "", "empty CSV"),
    ],
)
def test_malformed_files_give_one_line_errors(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_trajectory(path)
    assert message in str(info.value) and "\n" not in str(info.value)
    assert str(path) in str(info.value)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_tum(tmp_path / "none.tum")
    (tmp_path / "bin.tum").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(InputError, match="unreadable"):
        read_tum(tmp_path / "bin.tum")


def test_write_is_atomic(tmp_path):
    path = tmp_path / "a.csv"
    write_csv(path, _traj())
    before = path.read_text()
    bad = _traj()
    bad.q = bad.q[:, :3]
    with pytest.raises(InputError, match="do not match"):
        write_csv(path, bad)
    assert path.read_text() == before and len(list(tmp_path.iterdir())) == 1
