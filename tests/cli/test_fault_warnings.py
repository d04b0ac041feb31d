"""Through the command line: a simulated weather front makes ``estimate`` say which protection fired; the clean recording says nothing."""

from __future__ import annotations

import pytest

from mario_fg.cli import main


@pytest.mark.parametrize("fault", [None, "weather-front:t_start_s=10,duration_s=60,delta_pa=-300"])
def test_estimate_names_the_baro_drift_protection_on_a_weather_front_only(tmp_path, capsys, fault):
    rec = tmp_path / "rec.h5"
    args = ["simulate", "--duration", "80", "--seed", "5", "--scenario", "office", "--out", str(rec)]
    assert main(args + (["--fault", fault] if fault else [])) == 0
    capsys.readouterr()
    assert main(["estimate", str(rec), "--method", "graph-fused", "--backbone", "tlio", "--sensors", "all", "--out", str(tmp_path / "e.tum"), "--quiet"]) == 0
    fired = [line for line in capsys.readouterr().err.splitlines() if "fault protections fired" in line]
    assert any("baro_drift_intervals" in line for line in fired) == (fault is not None), fired


def test_classical_estimate_names_the_imu_whose_gyro_bias_jumped(tmp_path, capsys):
    rec = tmp_path / "rec.h5"
    fault = "imu-bias-jump:stream=imu2,t_s=30,accel_mps2=0/0/0,gyro_rads=0/0/0.02"
    assert main(["simulate", "--duration", "60", "--seed", "5", "--scenario", "walk", "--out", str(rec), "--fault", fault]) == 0
    capsys.readouterr()
    assert main(["estimate", str(rec), "--method", "classical", "--sensors", "all", "--out", str(tmp_path / "e.tum"), "--quiet"]) == 0
    fired = " ".join(line for line in capsys.readouterr().err.splitlines() if "fault protections fired" in line)
    assert "imu2_bias_jump_intervals" in fired and "imu1_bias_jump_intervals" not in fired, fired
