"""Real Aria sensor check: stream rates, noise, two-IMU consistency, magnetometer heading and
barometric altitude on the shared real VRS samples, through the project's loader and preprocessing.

    python scripts/aria_sensor_check.py [--out results/aria_sensor_check]

Writes ``OUT.md`` and ``OUT.json``. Needs projectaria-tools and ``../shared/data`` (or $MARIO_FG_DATA).
"""

from __future__ import annotations

import argparse
import itertools
import sys

import numpy as np
from _common import command_line
from scipy.spatial.transform import Rotation, Slerp

from mario_fg.atomic import write_report
from mario_fg.data.load import load_any
from mario_fg.data.recording import ImuStream, Recording
from mario_fg.data.resample import interp_columns
from mario_fg.paths import data_root
from mario_fg.preprocess.baro import moving_average, pressure_to_altitude
from mario_fg.preprocess.mag import dip_angle, mag_heading

RECORDINGS = {
    "gen1_aea": "aria/gen1_aea_recording/recording.vrs",
    "gen2_unit_test": "aria/gen2_unit_test/aria_gen2_unit_test_sequence_with_bluetooth.vrs",
}
REST_WINDOW_S = 0.1
REST_GYRO_MAX = 0.05
"""rad/s: a window counts as at rest when every |gyro| sample stays below this."""
UP_WINDOW_S = 0.05
LAG_MARGIN_S = 0.02
LAGS_MS = np.arange(-4.0, 4.01, 0.25)
"""Candidate lags of the primary IMU's stamps behind the secondary's (ms)."""
BARO_SMOOTH_SAMPLES = 5


def stream_rates(rec: Recording) -> dict:
    """Per stream: samples, nominal and measured rates (median and mean interval), jitter."""
    out = {}
    for role, s in rec.streams().items():
        dt = np.diff(s.t)
        nominal = rec.metadata["nominal_rate_hz"][s.name]
        median_hz = float(1.0 / np.median(dt))
        out[role] = {
            "name": s.name,
            "samples": int(len(s.t)),
            "nominal_hz": nominal,
            "median_hz": median_hz,
            "mean_hz": float((len(s.t) - 1) / (s.t[-1] - s.t[0])),
            "deviation_pct": 100.0 * (median_hz - nominal) / nominal,
            "dt_jitter_us": float(np.std(dt) * 1e6),
        }
    return out


def rest_windows(imu: ImuStream) -> int:
    """Number of disjoint ``REST_WINDOW_S`` windows in which the gyro stays below ``REST_GYRO_MAX``."""
    n = max(int(round(REST_WINDOW_S * imu.rate_hz)), 2)
    w = np.linalg.norm(imu.gyro, axis=1)
    return int(sum(np.all(w[i : i + n] < REST_GYRO_MAX) for i in range(0, len(w) - n + 1, n)))


def difference_noise(x: np.ndarray, rate_hz: float) -> dict:
    """Upper bound on white noise from first differences: std(diff)/sqrt(2) per axis, and as a density."""
    sigma = np.std(np.diff(x, axis=0), axis=0) / np.sqrt(2.0)
    return {"sigma": np.atleast_1d(sigma).tolist(), "density": (np.atleast_1d(sigma) / np.sqrt(rate_hz)).tolist()}


def body_rate(imu: ImuStream, R_B_S: np.ndarray | None = None) -> np.ndarray:
    """Angular rate in B (rad/s): the gyro rotated by ``R_B_S`` (default: the stream's extrinsic)."""
    R = imu.T_B_S[:3, :3] if R_B_S is None else R_B_S
    return imu.gyro @ R.T


def imu_consistency(rec: Recording) -> dict:
    """RMS difference of the two IMUs' body rates on the secondary IMU's times, with and without extrinsics."""
    t = rec.imu2.t[(rec.imu2.t >= rec.imu.t[0]) & (rec.imu2.t <= rec.imu.t[-1])]
    w1 = interp_columns(t, rec.imu.t, body_rate(rec.imu))
    w2 = interp_columns(t, rec.imu2.t, body_rate(rec.imu2))
    raw1 = interp_columns(t, rec.imu.t, rec.imu.gyro)
    raw2 = interp_columns(t, rec.imu2.t, rec.imu2.gyro)
    rms = float(np.sqrt(np.mean(np.sum((w1 - w2) ** 2, axis=1))))
    return {
        "rms_rate_rad_s": float(np.sqrt(np.mean(np.sum(w1**2, axis=1)))),
        "rms_difference_rad_s": rms,
        "rms_difference_sensor_frames_rad_s": float(np.sqrt(np.mean(np.sum((raw1 - raw2) ** 2, axis=1)))),
    }


def attitude_chain(imu: ImuStream) -> Slerp:
    """R_B0_B(t): the body attitude relative to the first sample from the gyro (midpoint rule)."""
    w = body_rate(imu)
    inc = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) * np.diff(imu.t)[:, None])
    chain = [Rotation.identity()]
    for d in inc:
        chain.append(chain[-1] * d)
    return Slerp(imu.t, Rotation.concatenate(chain))


def signed_permutations() -> list[np.ndarray]:
    """The 48 signed axis permutations (proper and improper)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            P = np.zeros((3, 3))
            P[range(3), perm] = signs
            out.append(P)
    return out


def up_vectors(rec: Recording) -> np.ndarray:
    """Up in B at each mag sample: the secondary IMU's specific force averaged over ±``UP_WINDOW_S``."""
    f_B = rec.imu2.accel @ rec.imu2.T_B_S[:3, :3].T
    return np.array([f_B[np.abs(rec.imu2.t - t) <= UP_WINDOW_S].mean(axis=0) for t in rec.mag.t])


def mag_frame_spread(rec: Recording) -> dict:
    """RMS spread (µT) of the field carried back to the first body attitude, for candidate mag frames.

    A world-fixed field stays constant in B0 = body at t0 only in the right frame; the gyro
    of ``imu-left`` gives R_B0_B(t). Candidates: the three sensor frames, the loader's choice,
    and (``search``) every signed axis permutation of the device and IMU frames, best first,
    with the dip each implies. A field and its negative spread alike: the dip's sign (north
    of the magnetic equator: positive) picks between them.
    """
    chain = attitude_chain(rec.imu2)
    t = rec.mag.t
    ok = (t >= rec.imu2.t[0]) & (t <= rec.imu2.t[-1])
    R0 = chain(t[ok])
    up = up_vectors(rec)

    def spread(R_B_M: np.ndarray) -> float:
        m = R0.apply(rec.mag.field[ok] @ R_B_M.T)
        return float(np.sqrt(np.mean(np.sum((m - m.mean(axis=0)) ** 2, axis=1))))

    frames = {"imu-left": rec.imu2.T_B_S[:3, :3], "imu-right": rec.imu.T_B_S[:3, :3], "device": rec.baro.T_B_S[:3, :3]}
    out = {"rotation_over_span_deg": float(np.degrees((R0[0].inv() * R0[-1]).magnitude())), "samples": int(ok.sum())}
    for name, R in {**frames, "loader": rec.mag.T_B_S[:3, :3]}.items():
        out[f"spread_uT_{name}"] = spread(R)
    rows = []
    for name, R in frames.items():
        for P in signed_permutations():
            dip = np.degrees(dip_angle(rec.mag.field @ (R @ P).T, up))
            rows.append({"frame": name, "P": P.tolist(), "det": round(float(np.linalg.det(P))), "spread_uT": spread(R @ P),
                         "dip_deg_mean": float(np.mean(dip))})
    out["search"] = sorted(rows, key=lambda r: (r["spread_uT"], -r["dip_deg_mean"]))[:6]
    return out


def imu_lag(rec: Recording) -> dict:
    """Lag (ms) of the primary IMU's stamps behind the secondary's that best aligns their body rates,
    on the loader's times (factory offsets applied) and with the relative factory shift undone."""
    t = rec.imu2.t[(rec.imu2.t > rec.imu.t[0] + LAG_MARGIN_S) & (rec.imu2.t < rec.imu.t[-1] - LAG_MARGIN_S)]
    w1, w2 = body_rate(rec.imu), interp_columns(t, rec.imu2.t, body_rate(rec.imu2))
    shifts = rec.metadata["time_shifts_s"]
    undo_ms = 1e3 * (shifts[rec.imu2.name] - shifts[rec.imu.name])

    def rms(lag_ms: float) -> float:
        return float(np.sqrt(np.mean(np.sum((interp_columns(t + lag_ms * 1e-3, rec.imu.t, w1) - w2) ** 2, axis=1))))

    def best(offset_ms: float) -> float:
        return float(LAGS_MS[int(np.argmin([rms(lag + offset_ms) for lag in LAGS_MS]))])

    return {
        "shifts_applied_ms": {k: 1e3 * v for k, v in shifts.items()},
        "best_lag_ms_corrected": best(0.0), "rms_at_zero_corrected": rms(0.0),
        "best_lag_ms_raw": best(-undo_ms), "rms_at_zero_raw": rms(-undo_ms),
    }


def magnetometer(rec: Recording) -> dict:
    """Field norm, dip and tilt-compensated heading (project preprocessing) per mag sample.

    The up vector is the secondary IMU's specific force averaged over ±``UP_WINDOW_S``, in B:
    the static approximation (no attitude estimate exists on 0.4 s); |f| − g bounds its error.
    """
    field_B = rec.mag.field @ rec.mag.T_B_S[:3, :3].T
    up = up_vectors(rec)
    psi = np.degrees(mag_heading(field_B, up))
    return {
        "field_norm_uT": np.linalg.norm(field_B, axis=1).tolist(),
        "dip_deg": np.degrees(dip_angle(field_B, up)).tolist(),
        "heading_deg": psi.tolist(),
        "up_norm_minus_g": (np.linalg.norm(up, axis=1) - 9.81).tolist(),
        "noise": difference_noise(rec.mag.field, rec.mag.rate_hz),
    }


def barometer(rec: Recording) -> dict:
    """ISA altitude (project preprocessing) of the raw and the 0.1 s-averaged pressure."""
    p = rec.baro.pressure
    h = pressure_to_altitude(p)
    h_avg = moving_average(h, BARO_SMOOTH_SAMPLES)
    temp = rec.baro.temperature
    return {
        "pressure_mean_pa": float(np.mean(p)),
        "pressure_ptp_pa": float(np.ptp(p)),
        "pressure_noise_pa": difference_noise(p, rec.baro.rate_hz)["sigma"][0],
        "altitude_isa_mean_m": float(np.mean(h)),
        "altitude_std_m": float(np.std(h)),
        "altitude_smoothed_std_m": float(np.std(h_avg)),
        "temperature_c": None if temp is None else float(np.mean(temp)),
    }


def check(rec: Recording) -> dict:
    imus = {}
    for role in ("imu", "imu2"):
        s = getattr(rec, role)
        imus[s.name] = {
            "rest_windows": rest_windows(s),
            "gyro_norm_median_rad_s": float(np.median(np.linalg.norm(s.gyro, axis=1))),
            "accel_norm_mean_m_s2": float(np.mean(np.linalg.norm(s.accel, axis=1))),
            "gyro_noise": difference_noise(s.gyro, s.rate_hz),
            "accel_noise": difference_noise(s.accel, s.rate_hz),
            "temperature_c": None if s.temperature is None else float(np.mean(s.temperature)),
        }
    return {
        "device_version": rec.metadata["device_version"],
        "duration_s": rec.duration,
        "rates": stream_rates(rec),
        "imus": imus,
        "imu_consistency": imu_consistency(rec),
        "imu_lag": imu_lag(rec),
        "magnetometer": magnetometer(rec),
        "mag_frame_check": mag_frame_spread(rec),
        "barometer": barometer(rec),
        "assumptions": rec.metadata["assumptions"],
    }


def _fmt(xs, nd: int = 1) -> str:
    return ", ".join(f"{x:.{nd}f}" for x in xs)


def report(results: dict, command: str) -> str:
    lines = [
        "# Real Aria sensor check",
        "",
        f"Generated by `{command}` from the shared real VRS samples (`../shared/data/aria`), read with",
        "`mario_fg.data.load.load_any` (factory rectification, CPF extrinsics) and the project's preprocessing",
        "(`mario_fg.preprocess.mag`, `mario_fg.preprocess.baro`).",
        "",
        "## Stream rates",
        "",
        "| recording | stream | samples | nominal Hz | measured Hz (median dt) | deviation % | dt jitter µs |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        for s in r["rates"].values():
            lines.append(
                f"| {key} ({r['device_version']}, {r['duration_s']:.3f} s) | {s['name']} | {s['samples']} | {s['nominal_hz']:g} | "
                f"{s['median_hz']:.2f} | {s['deviation_pct']:+.2f} | {s['dt_jitter_us']:.1f} |"
            )
    lines += [
        "",
        "## IMUs: rest, noise, two-IMU consistency",
        "",
        f"At rest = a {REST_WINDOW_S:g} s window with every |gyro| < {REST_GYRO_MAX} rad/s. Neither sample holds one",
        "(both heads move), so white noise is given only as an upper bound from first differences,",
        "std(diff)/√2 per axis (motion adds to it), and as the matching density σ/√f.",
        "",
        "| recording | IMU | rest windows | median \\|ω\\| rad/s | mean \\|f\\| m/s² | gyro σ bound mrad/s (x,y,z) | accel σ bound m/s² (x,y,z) | gyro density bound rad/s/√Hz | temp °C |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        for name, s in r["imus"].items():
            g = s["gyro_noise"]
            temp = "n/a" if s["temperature_c"] is None else f"{s['temperature_c']:.1f}"
            lines.append(
                f"| {key} | {name} | {s['rest_windows']} | {s['gyro_norm_median_rad_s']:.3f} | {s['accel_norm_mean_m_s2']:.3f} | "
                f"{_fmt(np.array(g['sigma']) * 1e3, 2)} | {_fmt(s['accel_noise']['sigma'], 3)} | {max(g['density']):.1e} | {temp} |"
            )
    lines += [
        "",
        "Two-IMU consistency (a check of the factory extrinsics): both gyros rotated into the CPF must",
        "measure the same body rate. RMS of the difference on the secondary IMU's times:",
        "",
        "| recording | RMS body rate rad/s | RMS difference, in B (with T_B_S) | RMS difference, sensor frames as read |",
        "|---|---|---|---|",
    ]
    for key, r in results.items():
        c = r["imu_consistency"]
        lines.append(f"| {key} | {c['rms_rate_rad_s']:.3f} | {c['rms_difference_rad_s']:.4f} | {c['rms_difference_sensor_frames_rad_s']:.3f} |")
    lines += [
        "",
        "## Time offsets (factory calibration)",
        "",
        "projectaria-tools documents (\"Temporal Alignment of Aria Sensor Data\") that the value valid at device",
        "time t is the sample series at t + dt_Device_Sensor + 0.5 Δt, dt from the factory calibration per",
        "accelerometer and gyroscope (`get_time_offset_sec_device_accel/gyro`), and about +5 ms for the Gen1",
        "magnetometer (none for the barometer). The loader applies them (`mario_fg.data.aria`: times moved to",
        "the gyro's valid instants, accelerometer interpolated onto them). Check: the lag of the primary IMU's",
        "stamps behind the secondary's that best aligns the two body rates (0.25 ms grid), with the factory",
        "shifts and with their relative part undone (raw stamps):",
        "",
        "| recording | shifts applied ms (imu-right, imu-left, mag0) | best lag, corrected ms | RMS diff at 0, corrected rad/s | best lag, raw stamps ms | RMS diff at 0, raw rad/s |",
        "|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        g = r["imu_lag"]
        sh = g["shifts_applied_ms"]
        lines.append(
            f"| {key} | {sh['imu-right']:+.2f}, {sh['imu-left']:+.2f}, {sh['mag0']:+.2f} | {g['best_lag_ms_corrected']:+.2f} | "
            f"{g['rms_at_zero_corrected']:.4f} | {g['best_lag_ms_raw']:+.2f} | {g['rms_at_zero_raw']:.4f} |"
        )
    lines += [
        "",
        "Gen1: the factory offsets predict imu-right 2.16 ms behind imu-left and the gyros agree; applying them",
        "nearly halves the two-IMU difference. Gen2: the factory offsets are zero; the residual lag is within",
        "one grid step of the 800 Hz sampling and is left to the graph's clock alignment (`preprocess.time_offset`).",
    ]
    lines += [
        "",
        "## Magnetometer: field, dip, heading (project preprocessing)",
        "",
        "Up vector: the secondary IMU's specific force averaged over ±50 ms, in B (static approximation;",
        "|f| − g shows how far from static). Heading ψ: `mario_fg.preprocess.mag.mag_heading` (compass",
        "heading of the CPF forward axis, from magnetic north towards east). Mag frame as assumed by the",
        "loader (see below).",
        "",
        "| recording | samples | \\|B\\| µT | dip ° | heading ψ ° | \\|f\\| − g m/s² |",
        "|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        m = r["magnetometer"]
        lines.append(
            f"| {key} | {len(m['heading_deg'])} | {min(m['field_norm_uT']):.1f}–{max(m['field_norm_uT']):.1f} | "
            f"{min(m['dip_deg']):.1f}–{max(m['dip_deg']):.1f} | {min(m['heading_deg']):.1f}–{max(m['heading_deg']):.1f} | "
            f"{min(m['up_norm_minus_g']):+.2f}–{max(m['up_norm_minus_g']):+.2f} |"
        )
    lines += [
        "",
        "Magnetometer frame check: Aria calibrations give `mag0` no extrinsic. A world-fixed field carried",
        "back to the first body attitude (gyro of `imu-left`) stays constant only in the right frame;",
        "RMS spread (µT) for the three sensor frames and the loader's choice:",
        "",
        "| recording | rotation over span ° | samples | imu-left frame | imu-right frame | device frame | loader | loader's assumption |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        f = r["mag_frame_check"]
        lines.append(
            f"| {key} | {f['rotation_over_span_deg']:.1f} | {f['samples']} | {f['spread_uT_imu-left']:.2f} | "
            f"{f['spread_uT_imu-right']:.2f} | {f['spread_uT_device']:.2f} | {f['spread_uT_loader']:.2f} | {r['assumptions']['mag0']} |"
        )
    lines += [
        "",
        "Search over the 48 signed axis permutations P of each frame (mag in B = R_B_frame P m), lowest",
        "spread first (a field and its negative spread alike; the higher dip is listed first):",
        "",
        "| recording | frame | P (rows) | det | spread µT | mean dip ° |",
        "|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        for row in r["mag_frame_check"]["search"]:
            P = "; ".join(" ".join(f"{x:+.0f}" for x in line) for line in row["P"])
            lines.append(f"| {key} | {row['frame']} | {P} | {row['det']:+d} | {row['spread_uT']:.2f} | {row['dip_deg_mean']:+.1f} |")
    lines += [
        "",
        "Reading. Gen1: every low-spread candidate puts the field 56–68° from the horizontal, where the",
        "former loader frame (imu-left as is: spread 4.1 µT, dip −12°) could not; the best, the device frame",
        "turned 180° about y, gives +60°, what a northern mid-latitude field dips (+50° to +70°), at 44.5 µT.",
        "The negative dip was therefore our frame assumption, not the factory calibration (our rectification",
        "equals projectaria-tools' `raw_to_rectified`) nor the location; the loader now uses that frame. The",
        "evidence is 4 samples over a 16° turn: a longer Gen1 recording should confirm it. Gen2: of the",
        "plain frames the device frame fits best (3.9 µT, dip about −8°, kept by the loader), but permuted",
        "imu-right / imu-left frames fit better still (1.7–1.9 µT) and agree on a dip of ±42–43°. With a",
        "65 µT field, above Earth's, the sample is indoors and disturbed, and the best candidates belong to",
        "different frames, so the Gen2 mag frame and sign stay unverified (loader unchanged), and so does",
        "real Aria magnetometer heading until a long recording with MPS confirms it.",
    ]
    lines += [
        "",
        "## Barometer: ISA altitude (project preprocessing)",
        "",
        f"`mario_fg.preprocess.baro.pressure_to_altitude`; smoothed = {BARO_SMOOTH_SAMPLES}-sample moving average (0.1 s; the",
        "paper's 5 s window is longer than the samples).",
        "",
        "| recording | mean pressure Pa | peak-to-peak Pa | noise σ bound Pa | ISA altitude m | altitude std m | smoothed std m | temp °C |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, r in results.items():
        b = r["barometer"]
        temp = "n/a" if b["temperature_c"] is None else f"{b['temperature_c']:.1f}"
        lines.append(
            f"| {key} | {b['pressure_mean_pa']:.1f} | {b['pressure_ptp_pa']:.2f} | {b['pressure_noise_pa']:.2f} | "
            f"{b['altitude_isa_mean_m']:.1f} | {b['altitude_std_m']:.3f} | {b['altitude_smoothed_std_m']:.3f} | {temp} |"
        )
    lines += ["", f"Reproduce: `{command}` (deterministic; data: the two VRS samples under `../shared/data/aria`)."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/aria_sensor_check", help="output path without extension")
    args = parser.parse_args(argv)
    root = data_root()
    results = {key: check(load_any(root / rel)) for key, rel in RECORDINGS.items()}
    command = command_line(argv)
    text = report(results, command)
    write_report(args.out, results, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
