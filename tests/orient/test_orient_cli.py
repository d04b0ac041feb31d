"""``mario-fg orient`` and the BROAD reader: CSV output, one-line errors."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from mario_fg.cli import main
from mario_fg.data.broad import load_broad_trial
from mario_fg.errors import InputError


def test_orient_writes_csv(tmp_path, synthetic_trial, write_broad):
    tr = synthetic_trial(duration_s=8.0)
    path = tmp_path / "trial.hdf5"
    write_broad(path, tr)
    out = tmp_path / "sub" / "est.csv"
    assert main(["orient", str(path), "--out", str(out), "--quiet"]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "t,qw,qx,qy,qz"
    assert len(lines) == 1 + len(tr["t"])
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], tr["t"], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(data[:, 1:], axis=1), 1.0, atol=1e-6)
    assert [p.name for p in out.parent.iterdir()] == ["est.csv"]


def test_orient_bad_file_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.hdf5"
    bad.write_text("not hdf5")
    out = tmp_path / "est.csv"
    assert main(["orient", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mario-fg orient: error:") and str(bad) in err
    assert len(err.splitlines()) == 1
    assert not out.exists()


def test_reader_names_missing_datasets(tmp_path):
    path = tmp_path / "partial.hdf5"
    with h5py.File(path, "w") as f:
        f.attrs["sampling_rate"] = 100.0
        f["imu_gyr"] = np.zeros((10, 3))
    with pytest.raises(InputError, match="imu_acc, imu_mag"):
        load_broad_trial(path)


def test_reader_rejects_bad_shapes_and_missing_rate(tmp_path, synthetic_trial, write_broad):
    tr = synthetic_trial(duration_s=1.0)
    path = tmp_path / "t.hdf5"
    write_broad(path, tr)
    with h5py.File(path, "a") as f:
        del f["imu_mag"]
        f["imu_mag"] = np.zeros((5, 3))
    with pytest.raises(InputError, match="imu_mag has shape"):
        load_broad_trial(path)
    with h5py.File(path, "a") as f:
        del f.attrs["sampling_rate"]
    with pytest.raises(InputError, match="sampling_rate"):
        load_broad_trial(path)
