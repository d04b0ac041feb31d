"""Hostile inputs through the command line: count tracebacks, silent wrong results, destroyed files and hangs.

Every case of issue 16's classes 2-6 (and more of the same kind) builds its bad input from a
short simulated walk (``--seed``, 12 s) in a scratch folder, runs ``mario_fg.cli.main`` in this
process (signals and concurrent runs in subprocesses) and sorts the outcome:

* ``traceback``: an exception escaped ``main`` (or a subprocess printed a traceback);
* ``hang``: the case ran past ``--limit`` seconds (SIGALRM);
* ``destroyed``: an input file, or an output that existed before, was changed or removed;
* ``silent``: the input needs a word (``expect`` "error" or "warn") and the run exited 0 without
  one that names the problem (keywords), or a robust-handling case gave a wrong result;
* ``misleading``: a refusal or warning came, but it names the wrong cause, or usable input was
  refused (over-strict);
* ``clean``: what the case expects.

The address space is limited (``--max-gib``) so that a runaway allocation fails at once.

    nice -n 10 python scripts/hostile_inputs.py --seed 0 --label after --out results/hostile_inputs.json

The same cases on the code before issue 16 (commit 91d19a0), for the before/after counts::

    git archive 91d19a0 | tar -x -C /tmp/before
    PYTHONPATH=/tmp/before nice -n 10 python scripts/hostile_inputs.py --seed 0 --label before --out results/hostile_inputs_before.json
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import hashlib
import io
import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from _common import provenance

from mario_fg.atomic import write_text_atomic
from mario_fg.cli import main
from mario_fg.data.h5format import save_recording
from mario_fg.data.recording import Recording, stream_rows
from mario_fg.data.tlio import export_tlio
from mario_fg.data.trajectory import Trajectory, ground_truth_trajectory, write_tum
from mario_fg.sim import SimConfig, simulate_recording

YEAR_NS = 365 * 24 * 3600 * 10**9


@dataclass
class Case:
    """One hostile input: the class (issue 16), argv (built in the scratch folder) and what a good tool does.

    ``expect``: ``error`` (exit != 0, one line naming it), ``warn`` (exit 0 and a warning), ``either``
    (a refusal or a warning), ``ok`` (exit 0; any warning is fine). ``keywords``: one of them must be
    in the message (lower case). ``check``: extra test of a successful run's result (True = right).
    """

    name: str
    cls: int
    argv: list[str]
    expect: str
    keywords: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    check: Callable[[], bool] | None = None
    subprocess: Callable[[], tuple[int, str]] | None = None
    limit_s: float | None = None


@dataclass
class Result:
    name: str
    cls: int
    outcome: str
    code: int | None
    message: str
    wall_s: float
    detail: str = ""
    notes: list[str] = field(default_factory=list)


class Hang(Exception):
    pass


def _alarm(_signum, _frame):
    raise Hang()


def _digest(path: Path) -> str | None:
    if not path.exists() or not path.is_file():
        return "dir" if path.is_dir() else None
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _tree_digest(paths: list[Path]) -> dict[str, str | None]:
    out = {}
    for p in paths:
        if p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file():
                    out[str(q)] = _digest(q)
        else:
            out[str(p)] = _digest(p)
    return out


def run_case(case: Case, limit_s: float, scratch: str) -> Result:
    watched = [Path(p) for p in case.inputs]
    before = _tree_digest(watched)
    err, out = io.StringIO(), io.StringIO()
    code: int | None = None
    crash = ""
    t0 = time.perf_counter()
    if case.subprocess is not None:
        code, text = case.subprocess()
        err.write(text)
        if "Traceback" in text:
            crash = text.strip().splitlines()[-1]
    else:
        signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, case.limit_s or limit_s)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), warnings.catch_warnings():
                warnings.simplefilter("always")
                code = main(case.argv)
        except Hang:
            code = None
            crash = "hang"
        except SystemExit as exc:  # argparse: usage + error, exit 2
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException as exc:  # noqa: BLE001 - the point: count what escapes
            crash = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:200]
            traceback.clear_frames(exc.__traceback__)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
    wall = time.perf_counter() - t0
    after = _tree_digest(watched)
    text = err.getvalue()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ": error: " in ln or ln.startswith("usage:") is False and "error:" in ln]
    warns = [ln for ln in lines if ": warning: " in ln]
    message = (errors or warns or lines or [""])[-1][:300]
    said = re.sub(re.escape(scratch) + r"\S*", "PATH", " ".join(errors + warns)).lower()  # file names may not match keywords
    named = not case.keywords or any(k in said for k in case.keywords)
    changed = [p for p in before if before[p] is not None and after.get(p) != before[p]]
    if crash == "hang":
        outcome = "hang"
    elif crash:
        outcome = "traceback"
    elif changed:
        outcome = "destroyed"
    elif case.expect == "error":
        outcome = "silent" if code == 0 and not warns else ("clean" if code != 0 and named and len(errors) >= 1 else "misleading")
        if code == 0 and warns and named:
            outcome = "clean"  # warned and carried on: acceptable detection
    elif case.expect == "warn":
        if code == 0 and warns and named:
            outcome = "clean"
        elif code == 0 and not warns:
            outcome = "silent"
        elif code != 0 and named:
            outcome = "clean"  # refused, naming it: also a detection
        else:
            outcome = "misleading"
    elif case.expect == "either":
        outcome = "clean" if (errors or warns) and named else ("silent" if code == 0 else "misleading")
    else:  # ok
        outcome = "clean" if code == 0 else "misleading"
    if outcome == "clean" and code == 0 and case.check is not None:
        try:
            good = bool(case.check())
        except Exception as exc:  # noqa: BLE001
            good = False
            crash = f"check failed: {type(exc).__name__}: {exc}"
        if not good:
            outcome = "silent"
    return Result(case.name, case.cls, outcome, code, message, round(wall, 2), crash or (f"changed {changed[:2]}" if changed else ""))


# ---- building bad inputs ---------------------------------------------------------------------


def base_recording(seed: int, duration: float = 12.0, scenario: str = "walk") -> Recording:
    return simulate_recording(SimConfig(scenario=scenario, duration=duration, seed=seed))


def save(rec: Recording, path: Path) -> str:
    save_recording(rec, path)
    return str(path)


def edit_h5(src: str, dst: Path, fn: Callable[[h5py.File], None]) -> str:
    dst.write_bytes(Path(src).read_bytes())
    with h5py.File(dst, "r+") as f:
        fn(f)
    return str(dst)


def _replace(f: h5py.File, name: str, data) -> None:
    del f[name]
    f.create_dataset(name, data=data)


def cut_stream(rec: Recording, role: str, keep) -> None:
    """Keep the samples of stream ``role`` where ``keep(t)`` is true (every per-sample array)."""
    stream = getattr(rec, role)
    setattr(rec, role, stream_rows(stream, keep(stream.t)))


def flip_bit(x: np.ndarray, index: tuple, bit: int) -> np.ndarray:
    y = np.array(x, dtype=np.float64, copy=True)
    view = y.view(np.uint64)
    view[index] ^= np.uint64(1) << np.uint64(bit)
    return y


def tum_text(traj: Trajectory, order: str = "xyzw", pos_scale: float = 1.0, invert: bool = False) -> str:
    q = traj.q.copy()
    if invert:
        q[:, 1:] *= -1
    cols = {"xyzw": [1, 2, 3, 0], "wxyz": [0, 1, 2, 3]}[order]
    a = np.column_stack([traj.t, traj.p * pos_scale, q[:, cols]])
    buf = io.StringIO()
    np.savetxt(buf, a, fmt="%.9f")
    return buf.getvalue()


def _ate(est_path: Path, rec: Recording) -> float:
    from mario_fg.data.trajectory import read_trajectory
    from mario_fg.eval import evaluate_trajectories

    return evaluate_trajectories(read_trajectory(est_path), ground_truth_trajectory(rec.ground_truth)).metrics["ate"]


def _subprocess(argv: list[str], sig: int | None = None, after_s: float = 0.0, timeout: float = 120.0, env=None) -> tuple[int, str]:
    proc = subprocess.Popen([sys.executable, "-m", "mario_fg.cli", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    if sig is not None:
        time.sleep(after_s)
        proc.send_signal(sig)
    try:
        _out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _out, err = proc.communicate()
        return -9, "Traceback: hang (subprocess timeout)\n" + err
    return proc.returncode, err


def build_cases(d: Path, seed: int) -> list[Case]:
    rec = base_recording(seed)
    good = save(rec, d / "good.h5")
    gt = ground_truth_trajectory(rec.ground_truth)
    gt_tum = d / "gt.tum"
    write_tum(gt_tum, gt)
    est_tum = d / "est.tum"
    write_tum(est_tum, Trajectory(gt.t[::10], gt.p[::10] + 0.05, gt.q[::10]))
    tlio = d / "tlio"
    export_tlio(rec, tlio)
    broad = d / "trial.hdf5"
    with h5py.File(broad, "w") as f:
        n = 1000
        f.create_dataset("imu_gyr", data=np.interp(np.arange(n) * 0.01, rec.imu.t, rec.imu.gyro[:, 0])[:, None] * [1, 0.5, 0.2])
        f.create_dataset("imu_acc", data=np.tile([0.0, 0.0, 9.81], (n, 1)))
        f.create_dataset("imu_mag", data=np.tile([20.0, 0.0, -40.0], (n, 1)))
        f.attrs["sampling_rate"] = 100.0
    cases: list[Case] = []
    add = cases.append
    S = str

    # -- class 2: outputs that destroy inputs (each case on its own copies) ----------------------
    import shutil

    def private(src: Path, name: str) -> Path:
        dst = d / "c2" / name
        dst.parent.mkdir(exist_ok=True)
        (shutil.copytree if src.is_dir() else shutil.copyfile)(src, dst)
        return dst

    (d / "sub").mkdir()
    for name in ("same path", "other spelling", "symlink", "hard link"):
        tag = name.replace(" ", "_")
        src = private(Path(good), f"{tag}.h5")
        out = {"same path": S(src), "other spelling": S(src.parent / ".." / "c2" / src.name)}.get(name)
        if name == "symlink":
            os.symlink(src, d / "c2" / "link.h5")
            out = S(d / "c2" / "link.h5")
        if name == "hard link":
            os.link(src, d / "c2" / "hard.h5")
            out = S(d / "c2" / "hard.h5")
        add(Case(f"estimate --out = input ({name})", 2, ["estimate", S(src), "--method", "strapdown", "--out", out], "error", ("input", "same"), (S(src),)))
    b2 = private(broad, "trial.hdf5")
    add(Case("orient --out = trial", 2, ["orient", S(b2), "--out", S(b2), "--quiet"], "error", ("input", "same"), (S(b2),)))
    e2, g2 = private(est_tum, "est.tum"), private(gt_tum, "gt.tum")
    add(Case("evaluate --json = --est", 2, ["evaluate", "--est", S(e2), "--gt", S(g2), "--json", S(e2)], "error", ("input", "same"), (S(e2), S(g2))))
    r2 = private(Path(good), "gt_rec.h5")
    add(Case("evaluate --json = --gt recording", 2, ["evaluate", "--est", S(e2), "--gt", S(r2), "--json", S(r2)], "error", ("input", "same"), (S(r2), S(e2))))
    sim_out = private(Path(good), "sim_out.h5")
    add(Case("simulate --tum = --out", 2, ["simulate", "--duration", "2", "--out", S(sim_out), "--tum", S(sim_out)], "error", ("same", "--tum"), (S(sim_out),)))
    sim_out2 = private(Path(good), "sim_out2.h5")
    add(Case("simulate --plot = --out", 2, ["simulate", "--duration", "2", "--out", S(sim_out2), "--plot", S(sim_out2)], "error", ("same", "--plot"), (S(sim_out2),)))
    t2 = private(tlio, "tlio_a")
    add(Case("simulate --tlio = folder holding --out", 2, ["simulate", "--duration", "2", "--out", S(t2 / "imu0_resampled.npy"), "--tlio", S(t2)], "error", ("same", "inside", "--tlio"), (S(t2),)))
    t3 = private(tlio, "tlio_b")
    add(Case("estimate TLIO folder --out its npy", 2, ["estimate", S(t3), "--method", "strapdown", "--out", S(t3 / "imu0_resampled.npy")], "error", ("input",), (S(t3),)))

    # -- class 3: tracebacks: output paths ------------------------------------------------------
    add(Case("estimate --out existing directory", 3, ["estimate", good, "--method", "strapdown", "--out", S(d / "sub")], "error", ("--out", "directory")))
    add(Case("estimate --out empty string", 3, ["estimate", good, "--method", "strapdown", "--out", ""], "error", ("--out", "empty")))
    add(Case("estimate --out read-only folder", 3, ["estimate", good, "--method", "strapdown", "--out", "/sys/est.tum"], "error", ("--out", "writ")))
    add(Case("estimate --out below a file", 3, ["estimate", good, "--method", "strapdown", "--out", S(gt_tum) + "/x.tum"], "error", ("--out", "not a folder", "directory")))
    add(Case("evaluate --json existing directory", 3, ["evaluate", "--est", S(est_tum), "--gt", S(gt_tum), "--json", S(d / "sub")], "error", ("--json", "directory")))
    add(Case("evaluate --json read-only", 3, ["evaluate", "--est", S(est_tum), "--gt", S(gt_tum), "--json", "/sys/m.json"], "error", ("--json", "writ")))
    add(Case("simulate --out directory", 3, ["simulate", "--duration", "2", "--out", S(d / "sub")], "error", ("--out", "directory")))
    add(Case("simulate --out empty", 3, ["simulate", "--duration", "2", "--out", ""], "error", ("--out",)))
    add(Case("simulate --tum read-only", 3, ["simulate", "--duration", "2", "--out", S(d / "s2.h5"), "--tum", "/sys/gt.tum"], "error", ("--tum", "writ")))
    add(Case("orient --out directory", 3, ["orient", S(broad), "--out", S(d / "sub"), "--quiet"], "error", ("--out", "directory")))
    add(Case("orient --out read-only", 3, ["orient", S(broad), "--out", "/sys/o.csv", "--quiet"], "error", ("--out", "writ")))

    # -- class 3: header values out of range ------------------------------------------------------
    add(Case("start_ns beyond int64", 3, ["info", edit_h5(good, d / "h_start.h5", lambda f: f.attrs.__setitem__("start_ns", np.uint64(2**64 - 1)))], "error", ("start_ns",)))
    add(Case("start_ns a float 1e30", 3, ["info", edit_h5(good, d / "h_startf.h5", lambda f: f.attrs.__setitem__("start_ns", 1e30))], "error", ("start_ns",)))
    add(Case("start_ns a string", 3, ["info", edit_h5(good, d / "h_starts.h5", lambda f: f.attrs.__setitem__("start_ns", "soon"))], "error", ("start_ns",)))
    add(Case("version a string", 3, ["info", edit_h5(good, d / "h_ver.h5", lambda f: f.attrs.__setitem__("version", "one"))], "error", ("version",)))
    add(Case("metadata not a JSON object", 3, ["info", edit_h5(good, d / "h_meta.h5", lambda f: f.attrs.__setitem__("metadata", "[1, 2]"))], "error", ("metadata",)))

    def huge(name: str, group: str, key: str, shape: tuple):
        def fn(f):
            del f[f"{group}/{key}"]
            f[group].create_dataset(key, shape=shape, dtype="int64" if key == "t_ns" else "float64", chunks=True)
        return edit_h5(good, d / name, fn)

    add(Case("imu t_ns claims 1e12 samples", 3, ["info", huge("h_huge_t.h5", "imu", "t_ns", (10**12,))], "error", ("imu", "sample", "size", "stor")))
    add(Case("imu gyro claims 1e12 samples", 3, ["estimate", huge("h_huge_g.h5", "imu", "gyro", (10**12, 3)), "--method", "strapdown", "--out", S(d / "o.tum")], "error", ("gyro",)))
    add(Case("baro pressure claims 1e10 samples", 3, ["info", huge("h_huge_b.h5", "baro", "pressure", (10**10,))], "either", ("pressure",)))
    add(Case("ground truth p claims 1e12 poses (info)", 3, ["info", huge("h_huge_gt.h5", "ground_truth", "p", (10**12, 3))], "error", ("ground_truth", "'p'")))

    def late(role: str, years: float):
        def fn(f):
            t = f[f"{role}/t_ns"][()]
            t[-1] += int(years * YEAR_NS)
            _replace(f, f"{role}/t_ns", t)
        return fn

    for role in ("imu", "imu2", "mag", "baro", "ground_truth"):
        path = edit_h5(good, d / f"late_{role}.h5", late(role, 30))
        expect = "ok" if role == "ground_truth" else "either"  # the estimate needs no ground truth
        add(Case(f"{role}: last timestamp 30 years late (estimate)", 3, ["estimate", path, "--method", "classical", "--sensors", "all", "--out", S(d / "o.tum"), "--quiet"], expect, ("gap", "late", "cover"), limit_s=90))
    add(Case("imu: last timestamp 30 years late (info)", 3, ["info", S(d / "late_imu.h5")], "either", ("gap", "late")))
    add(Case("ground truth 30 years late (evaluate)", 3, ["evaluate", "--est", S(est_tum), "--gt", S(d / "late_ground_truth.h5")], "ok"))

    # -- class 3: noise attributes -------------------------------------------------------------
    for label, value in (("zero", 0.0), ("NaN", np.nan), ("negative", -1e-3), ("inf", np.inf)):
        path = edit_h5(good, d / f"noise_{label}.h5", lambda f, v=value: f["imu"].attrs.__setitem__("gyro_noise_density", v))
        add(Case(f"imu gyro_noise_density {label} (classical)", 3, ["estimate", path, "--method", "classical", "--sensors", "base", "--out", S(d / "o.tum"), "--quiet"], "error", ("gyro_noise_density",), limit_s=90))
    path = edit_h5(good, d / "noise_str.h5", lambda f: f["imu"].attrs.__setitem__("accel_noise_density", "high"))
    add(Case("imu accel_noise_density a string", 3, ["info", path], "error", ("accel_noise_density",)))
    for role in ("mag", "baro"):
        path = edit_h5(good, d / f"noise_{role}.h5", lambda f, r=role: f[r].attrs.__setitem__("noise_std", 0.0))
        add(Case(f"{role} noise_std zero (classical)", 3, ["estimate", path, "--method", "classical", "--sensors", "all", "--out", S(d / "o.tum"), "--quiet"], "either", ("noise_std",), limit_s=90))
        path = edit_h5(good, d / f"noise_{role}_nan.h5", lambda f, r=role: f[r].attrs.__setitem__("noise_std", np.nan))
        add(Case(f"{role} noise_std NaN (info)", 3, ["info", path], "either", ("noise_std",)))

    # -- class 3: option values -------------------------------------------------------------------
    for opt, values in (("--lag", ("nan", "inf", "-1", "0")), ("--keyframe-hz", ("nan", "inf", "-2", "0"))):
        for v in values:
            add(Case(f"estimate {opt} {v}", 3, ["estimate", good, "--smoother", "fixed-lag", opt, v, "--out", S(d / "o.tum"), "--quiet"], "error", (opt,), limit_s=60))
    for cmd in (["simulate", "--duration", "2", "--out", S(d / "s.h5")], ["demo", "--duration", "10", "--no-plot", "--out", S(d / "demo")]):
        add(Case(f"{cmd[0]} --seed -1", 3, [*cmd, "--seed", "-1"], "error", ("--seed",)))
    for v in ("nan", "inf", "-5"):
        add(Case(f"simulate --duration {v}", 3, ["simulate", "--duration", v, "--out", S(d / "s.h5")], "error", ("--duration",)))
        add(Case(f"demo --duration {v}", 3, ["demo", "--duration", v, "--no-plot", "--out", S(d / "demo")], "error", ("--duration",)))
    add(Case("simulate --subjects -1 --benchmark", 3, ["simulate", "--benchmark", S(d / "bench"), "--subjects", "-1"], "error", ("--subjects",)))

    # -- class 3: TLIO folders ----------------------------------------------------------------
    def tlio_variant(name: str, calib=None, edit=None) -> str:
        out = d / name
        out.mkdir()
        a = np.load(tlio / "imu0_resampled.npy")
        if edit is not None:
            a = edit(a)
        np.save(out / "imu0_resampled.npy", a)
        text = (tlio / "calibration.json").read_text() if calib is None else calib
        (out / "calibration.json").write_text(text)
        return str(out)

    calibs = {
        "calibration a list": "[1, 2, 3]",
        "calibration a number": "42",
        "T_B_Device strings": json.dumps({"T_B_Device": [["a"] * 4] * 4}),
        "T_B_Device ragged": json.dumps({"T_B_Device": [[1, 0, 0], [0, 1]]}),
        "T_B_Device 3x3": json.dumps({"T_B_Device": np.eye(3).tolist()}),
        "T_B_Device not rigid": json.dumps({"T_B_Device": (2 * np.eye(4)).tolist()}),
        "T_B_Device NaN": json.dumps({"T_B_Device": [[float("nan")] * 4] * 4}).replace("NaN", "NaN"),
        "calibration empty file": "",
    }
    for i, (label, text) in enumerate(calibs.items()):
        add(Case(f"TLIO {label}", 3, ["info", tlio_variant(f"tlio_c{i}", text)], "error", ("calibration", "t_b_device", "json")))
    add(Case("TLIO imu name a dict (ignored)", 3, ["info", tlio_variant("tlio_name", json.dumps({"imu": {"a": 1}}))], "ok"))
    edits = {
        "zero quaternion rows": lambda a: (a.__setitem__((slice(100, 110), slice(7, 11)), 0.0), a)[1],
        "NaN quaternion": lambda a: (a.__setitem__((50, 7), np.nan), a)[1],
        "non-unit quaternions (x2)": lambda a: (a.__setitem__((slice(None), slice(7, 11)), a[:, 7:11] * 2), a)[1],
        "NaN gyro": lambda a: (a.__setitem__((20, 2), np.nan), a)[1],
        "Inf timestamp": lambda a: (a.__setitem__((-1, 0), np.inf), a)[1],
        "object array": lambda a: a.astype(object),
        "1-D array": lambda a: a[:, 0],
    }
    for i, (label, fn) in enumerate(edits.items()):
        add(Case(f"TLIO {label}", 3, ["estimate", tlio_variant(f"tlio_e{i}", edit=fn), "--method", "strapdown", "--out", S(d / "o.tum")], "error", ("nan", "quaternion", "ts_us", "(n, 17)", "npy")))

    # -- class 3: BROAD -------------------------------------------------------------------------
    def broad_variant(name: str, fn) -> str:
        out = d / name
        out.write_bytes(broad.read_bytes())
        with h5py.File(out, "r+") as f:
            fn(f)
        return str(out)

    for label, fn in (
        ("sampling_rate a string", lambda f: f.attrs.__setitem__("sampling_rate", "fast")),
        ("sampling_rate an array", lambda f: f.attrs.__setitem__("sampling_rate", [100.0, 200.0])),
        ("sampling_rate NaN", lambda f: f.attrs.__setitem__("sampling_rate", np.nan)),
        ("imu_gyr strings", lambda f: _replace(f, "imu_gyr", np.array([b"x"] * 1000))),
        ("imu_acc a group", lambda f: (f.__delitem__("imu_acc"), f.create_group("imu_acc"))),
    ):
        add(Case(f"BROAD {label}", 3, ["orient", broad_variant(f"broad_{len(cases)}.hdf5", fn), "--out", S(d / "o.csv"), "--quiet"], "error", ("sampling_rate", "imu_gyr", "imu_acc")))

    # -- class 3: bit flips in samples: no traceback, and the result as good as the clean run's -------
    clean_ate: dict[str, float] = {}

    def as_good_as_clean(out: Path, method: str) -> Callable[[], bool]:
        def check() -> bool:
            if method not in clean_ate:
                ref = d / f"clean_{method}.tum"
                with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                    main(["estimate", good, "--method", method, "--out", S(ref), "--quiet"])
                clean_ate[method] = _ate(ref, rec)
            return _ate(out, rec) <= 1.2 * clean_ate[method] + 0.05
        return check

    for bit, method, fld in ((62, "classical", "gyro"), (62, "strapdown", "gyro"), (61, "strapdown", "gyro"), (52, "strapdown", "gyro"), (62, "strapdown", "accel"), (61, "strapdown", "accel")):
        r = copy.deepcopy(rec)
        setattr(r.imu, fld, flip_bit(getattr(r.imu, fld), (5000, 1), bit))
        out = d / f"o_flip_{fld}{bit}_{method}.tum"
        add(Case(f"{fld} sample with bit {bit} flipped ({method})", 3, ["estimate", save(r, d / f"flip_{fld}{bit}_{method}.h5"), "--method", method, "--out", S(out), "--quiet"], "ok", check=as_good_as_clean(out, method), limit_s=90))
    r = copy.deepcopy(rec)
    r.baro.pressure = flip_bit(r.baro.pressure, (100,), 62)
    add(Case("baro sample with bit 62 flipped (classical)", 3, ["estimate", save(r, d / "flip_b.h5"), "--method", "classical", "--sensors", "baro", "--out", S(d / "o.tum"), "--quiet"], "either", ("pressure", "baro"), limit_s=90))

    # -- class 3: signals ------------------------------------------------------------------------
    def signalled(sig: int, after: float) -> tuple[int, str]:
        """Exit 0 (the case's own verdict) when: no traceback, the old output intact or a whole new one, no litter."""
        out = d / f"sig_{sig}_{after}.tum"
        write_tum(out, Trajectory(gt.t[:10], gt.p[:10], gt.q[:10]))
        old = out.read_bytes()
        code, err = _subprocess(["estimate", good, "--method", "classical", "--out", S(out), "--quiet"], sig, after)
        from mario_fg.data.trajectory import read_tum

        whole = out.read_bytes() == old or len(read_tum(out)) > 10
        litter = [q.name for q in d.iterdir() if q.name.startswith(f".{out.name}.")]
        said = code <= 0 or any(w in err for w in ("interrupted", "terminated"))  # < 0: killed before Python started
        problems = [x for x, bad in (("not one line", not said), ("output damaged", not whole), (f"litter {litter}", litter)) if bad]
        return (0 if not problems and "Traceback" not in err else 1), err + " ".join(problems)

    # from 0.5 s on: earlier, the Python interpreter itself is still starting (site, runpy) and prints its own traceback
    for sig, after in ((signal.SIGINT, 0.5), (signal.SIGINT, 1.0), (signal.SIGINT, 2.5), (signal.SIGTERM, 2.5), (signal.SIGTERM, 8.0), (signal.SIGINT, 8.0)):
        add(Case(f"{signal.Signals(sig).name} {after} s into estimate", 3, [], "ok", subprocess=lambda s_=sig, a=after: signalled(s_, a)))

    def concurrent() -> tuple[int, str]:
        out = d / "conc.tum"
        procs = [subprocess.Popen([sys.executable, "-m", "mario_fg.cli", "estimate", good, "--method", "strapdown", "--out", S(out)], stderr=subprocess.PIPE, text=True) for _ in range(3)]
        errs = "".join(p.communicate()[1] for p in procs)
        from mario_fg.data.trajectory import read_tum

        n = len(read_tum(out))
        litter = [p.name for p in d.iterdir() if p.name.startswith(".conc.tum")]
        return (0 if n > 100 and not litter else 1), errs + (f"litter {litter}" if litter else "")

    add(Case("three concurrent runs onto one output", 3, [], "ok", subprocess=concurrent))

    # -- class 4: silent wrong results ------------------------------------------------------------
    out4 = d / "o4.tum"
    for label, role, fld, value in (("accel 1e6 m/s^2", "imu", "accel", 1e6), ("gyro 1e3 rad/s", "imu", "gyro", 1e3), ("imu2 accel 1e6", "imu2", "accel", 1e6)):
        r = copy.deepcopy(rec)
        x = getattr(getattr(r, role), fld).copy()
        x[4000, 0] = value
        setattr(getattr(r, role), fld, x)
        out = d / f"o_spike_{role}_{fld}.tum"
        add(Case(f"single sample {label} (classical)", 4, ["estimate", save(r, d / f"spike_{role}_{fld}.h5"), "--method", "classical", "--out", S(out), "--quiet"], "either", (fld,), check=as_good_as_clean(out, "classical"), limit_s=90))
    r = copy.deepcopy(rec)
    r.imu.accel = r.imu.accel.copy()
    i0 = int(np.searchsorted(r.imu.t, 4.0))
    r.imu.accel[i0 : i0 + 5000, 1] = r.imu.accel[i0, 1]
    add(Case("stuck accel axis for 5 s", 4, ["estimate", save(r, d / "stuck.h5"), "--method", "strapdown", "--out", S(out4)], "either", ("stuck", "constant")))
    r = copy.deepcopy(rec)
    r.imu.gyro = r.imu.gyro.copy()
    r.imu.gyro[i0 : i0 + 3000, 2] = r.imu.gyro[i0, 2]
    add(Case("stuck gyro axis for 3 s", 4, ["info", save(r, d / "stuck_g.h5")], "either", ("stuck", "constant")))
    slow = base_recording(seed + 1, 20.0, "office")
    slow_deg = copy.deepcopy(slow)
    slow_deg.imu.gyro = np.degrees(slow_deg.imu.gyro)
    add(Case("gyro in deg/s on a slow (office) recording", 4, ["estimate", save(slow_deg, d / "slow_deg.h5"), "--method", "strapdown", "--out", S(out4)], "either", ("deg/s",)))
    slow2 = copy.deepcopy(slow)
    slow2.imu2.gyro = np.degrees(slow2.imu2.gyro)
    add(Case("second-IMU gyro in deg/s on a slow recording", 4, ["info", save(slow2, d / "slow_deg2.h5")], "either", ("deg/s",)))
    add(Case("clean slow recording: no deg/s alarm", 4, ["info", save(slow, d / "slow.h5")], "ok", check=None))
    tl_s = tlio_variant("tlio_seconds", edit=lambda a: (a.__setitem__((slice(None), 0), a[:, 0] * 1e-6), a)[1])
    add(Case("TLIO timestamps in seconds", 4, ["info", tl_s], "error", ("ts_us", "second")))
    tl_ns = tlio_variant("tlio_ns", edit=lambda a: (a.__setitem__((slice(None), 0), a[:, 0] * 1e3), a)[1])
    add(Case("TLIO timestamps in nanoseconds", 4, ["info", tl_ns], "error", ("ts_us", "nanosecond")))
    for label, kw in (("wxyz", dict(order="wxyz")), ("inverted", dict(invert=True)), ("positions in mm", dict(pos_scale=1000.0))):
        path = d / f"est_{label.replace(' ', '_')}.tum"
        path.write_text(tum_text(Trajectory(gt.t[::10], gt.p[::10], gt.q[::10]), **kw))
        add(Case(f"evaluate: TUM {label}", 4, ["evaluate", "--est", S(path), "--gt", S(gt_tum)], "either", {"wxyz": ("w x y z", "wxyz", "order"), "inverted": ("invert", "conjugate"), "positions in mm": ("mm", "millimet")}[label]))
    add(Case("evaluate: clean TUM (no convention alarm)", 4, ["evaluate", "--est", S(est_tum), "--gt", S(gt_tum)], "ok"))
    add(Case("estimate strapdown --imu-rate", 4, ["estimate", good, "--method", "strapdown", "--imu-rate", "--out", S(out4)], "error", ("imu-rate",)))

    # near-planar back-and-forth walk: se3 may flip it
    t = np.arange(0, 60, 0.1)
    x = 10 * np.sin(2 * np.pi * t / 30)
    p = np.column_stack([x, 0.05 * np.sin(2 * np.pi * t / 3), 1.6 + 0.01 * np.sin(2 * np.pi * t / 0.6)])
    yaw = np.where(np.cos(2 * np.pi * t / 30) >= 0, 0.0, np.pi)
    q = np.column_stack([np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)])
    g = Trajectory(t, p, q)
    rng = np.random.default_rng(seed)
    noise = np.column_stack([0.1 * rng.standard_normal(len(t)), 0.1 * rng.standard_normal(len(t)), 0.02 * rng.standard_normal(len(t))])
    write_tum(d / "planar_gt.tum", g)
    write_tum(d / "planar_est.tum", Trajectory(t, p + noise, q))
    # an estimate whose turns go the wrong way (mirrored path): se3 can flip it upside down onto the truth
    loop = np.column_stack([5 * np.sin(2 * np.pi * t / 40), 5 - 5 * np.cos(2 * np.pi * t / 40), 1.6 + 0.01 * np.sin(2 * np.pi * t / 0.6)])
    write_tum(d / "loop_gt.tum", Trajectory(t, loop, q))
    write_tum(d / "loop_mirrored.tum", Trajectory(t, loop * [1, -1, 1] + noise, q))
    add(Case("evaluate --align se3 on a near-planar back-and-forth walk", 4, ["evaluate", "--est", S(d / "planar_est.tum"), "--gt", S(d / "planar_gt.tum"), "--align", "se3"], "ok"))
    add(Case("evaluate --align se3 flips a mirrored near-planar loop", 4, ["evaluate", "--est", S(d / "loop_mirrored.tum"), "--gt", S(d / "loop_gt.tum"), "--align", "se3"], "either", ("tilt", "flip")))

    # -- class 5: long gaps ----------------------------------------------------------------------
    r = copy.deepcopy(rec)
    for role in ("imu", "imu2", "mag", "baro"):
        s = getattr(r, role)
        s.t = np.where(s.t > 6.0, s.t + 3600.0, s.t)
    gap_path = save(r, d / "gap_all.h5")
    for method in ("classical", "strapdown", "graph-fused"):
        add(Case(f"1-hour gap in every stream ({method})", 5, ["estimate", gap_path, "--method", method, "--out", S(d / "o5.tum"), "--quiet"], "either", ("gap",), limit_s=60))
    r = copy.deepcopy(rec)
    r.baro.t = np.where(r.baro.t > 6.0, r.baro.t + 3600.0, r.baro.t)
    add(Case("1-hour gap in the barometer only (classical)", 5, ["estimate", save(r, d / "gap_baro.h5"), "--method", "classical", "--out", S(d / "o5.tum"), "--quiet"], "either", ("gap", "baro"), limit_s=60))
    r = copy.deepcopy(rec)
    r.ground_truth.t = np.where(r.ground_truth.t > 6.0, r.ground_truth.t + 3600.0, r.ground_truth.t)
    add(Case("1-hour gap in the ground truth (evaluate)", 5, ["evaluate", "--est", S(est_tum), "--gt", save(r, d / "gap_gt.h5")], "ok", limit_s=60))

    # -- class 6: misleading or over-strict messages ----------------------------------------------
    r = copy.deepcopy(rec)
    cut_stream(r, "imu", lambda tt: tt <= tt[0])
    add(Case("1-sample primary IMU", 6, ["estimate", save(r, d / "one.h5"), "--out", S(d / "o6.tum")], "error", ("sample",)))
    r = copy.deepcopy(rec)
    for role in ("imu", "imu2", "mag", "baro"):
        getattr(r, role).t = getattr(r, role).t * 1000.0
    r.ground_truth.t = r.ground_truth.t * 1000.0
    if r.ground_truth.lower_body is not None:
        r.ground_truth.lower_body.t = r.ground_truth.lower_body.t * 1000.0
    add(Case("timestamps 1000x too large", 6, ["estimate", save(r, d / "t1000.h5"), "--out", S(d / "o6.tum")], "error", ("timestamp", "rate")))
    r = copy.deepcopy(rec)
    r.imu2.gyro = np.zeros_like(r.imu2.gyro)
    r.imu2.accel = np.zeros_like(r.imu2.accel)
    add(Case("all-zero second IMU (classical all)", 6, ["estimate", save(r, d / "zero2.h5"), "--method", "classical", "--out", S(d / "o6.tum"), "--quiet"], "warn", ("zero", "dead"), limit_s=90))
    csv_bom = d / "bom.csv"
    csv_bom.write_text("\ufeff" + "t,px,py,pz,qw,qx,qy,qz\n" + "".join(f"{tt:.3f},{tt:.3f},0,0,1,0,0,0\n" for tt in np.arange(0, 5, 0.1)), encoding="utf-8")
    add(Case("CSV with a UTF-8 BOM", 6, ["evaluate", "--est", S(csv_bom), "--gt", S(csv_bom)], "ok"))
    fifo = d / "fifo.tum"
    os.mkfifo(fifo)
    add(Case("FIFO as --est", 6, ["evaluate", "--est", S(fifo), "--gt", S(gt_tum)], "error", ("fifo", "regular"), limit_s=20))
    fifo_h5 = d / "fifo.h5"
    os.mkfifo(fifo_h5)
    add(Case("FIFO as recording", 6, ["info", S(fifo_h5)], "error", ("fifo", "regular"), limit_s=20))
    add(Case("/dev/zero as --gt", 6, ["evaluate", "--est", S(est_tum), "--gt", "/dev/zero"], "error", ("device", "regular"), limit_s=20))
    os.symlink(d / "loop_b.h5", d / "loop_a.h5")
    os.symlink(d / "loop_a.h5", d / "loop_b.h5")
    add(Case("symlink loop as recording", 6, ["estimate", S(d / "loop_a.h5"), "--out", S(d / "o6.tum")], "error", ("symlink", "loop")))
    add(Case("symlink loop as --est", 6, ["evaluate", "--est", S(d / "loop_a.h5") + ".tum", "--gt", S(gt_tum)], "error", ("not found", "loop")))
    os.symlink(d / "loop_b.tum", d / "loop_a.tum")
    os.symlink(d / "loop_a.tum", d / "loop_b.tum")
    add(Case("symlink loop as TUM --est", 6, ["evaluate", "--est", S(d / "loop_a.tum"), "--gt", S(gt_tum)], "error", ("symlink", "loop")))
    r = copy.deepcopy(rec)
    gtr = r.ground_truth
    keep = gtr.t >= 0.01
    gtr.t, gtr.p, gtr.q, gtr.v = gtr.t[keep], gtr.p[keep], gtr.q[keep], gtr.v[keep]
    gtr.activity = gtr.activity[keep] if gtr.activity is not None else None
    add(Case("ground truth starts 10 ms after the IMU (classical)", 6, ["estimate", save(r, d / "gt_late.h5"), "--method", "classical", "--out", S(d / "o6.tum"), "--quiet"], "ok", limit_s=90))
    r = copy.deepcopy(rec)
    r.ground_truth.p = r.ground_truth.p.copy()
    r.ground_truth.p[100:120] = np.nan
    add(Case("NaN only in the ground truth (classical)", 6, ["estimate", save(r, d / "gt_nan.h5"), "--method", "classical", "--out", S(d / "o6.tum"), "--quiet"], "ok", limit_s=90))
    r = copy.deepcopy(rec)
    r.imu2.accel = r.imu2.accel.copy()
    r.imu2.accel[200:260] = np.nan
    add(Case("NaN only in the second IMU (classical)", 6, ["estimate", save(r, d / "imu2_nan.h5"), "--method", "classical", "--out", S(d / "o6.tum"), "--quiet"], "warn", ("non-finite", "nan"), limit_s=90))
    r = copy.deepcopy(rec)
    r.baro.pressure = r.baro.pressure / 100
    add(Case("barometer in hPa (classical)", 6, ["estimate", save(r, d / "baro_hpa.h5"), "--method", "classical", "--out", S(d / "o6.tum"), "--quiet"], "either", ("hpa",), limit_s=90))
    r = copy.deepcopy(rec)
    r.imu2.t = r.imu2.t + 0.05
    add(Case("second-IMU clock 50 ms off (within the graph's search)", 6, ["info", save(r, d / "off50.h5")], "ok", check=None))
    r = copy.deepcopy(rec)
    r.imu2.t = r.imu2.t + 0.3
    add(Case("second-IMU clock 300 ms off: message names the search range", 6, ["info", save(r, d / "off300.h5")], "warn", ("100 ms",)))
    long_rec = save(base_recording(seed + 2, 20.0), d / "w20.h5")
    add(Case("--keyframe-hz 0.01 on 20 s", 6, ["estimate", long_rec, "--keyframe-hz", "0.01", "--out", S(d / "o6.tum"), "--quiet"], "error", ("--keyframe-hz",), limit_s=90))
    add(Case("--keyframe-hz 0.01 graph-fused on 20 s", 6, ["estimate", long_rec, "--method", "graph-fused", "--keyframe-hz", "0.01", "--out", S(d / "o6.tum"), "--quiet"], "error", ("--keyframe-hz",), limit_s=90))
    return cases


def main_script() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limit", type=float, default=60.0, help="seconds before a case counts as a hang")
    ap.add_argument("--max-gib", type=float, default=8.0, help="address-space limit (GiB)")
    ap.add_argument("--only", default="", help="run only the cases whose name contains this")
    ap.add_argument("--out", default="results/hostile_inputs.json")
    ap.add_argument("--label", default="", help="label stored in the JSON (e.g. before / after)")
    args = ap.parse_args()
    limit = int(args.max_gib * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hostile_") as tmp:
        cases = build_cases(Path(tmp), args.seed)
        results = []
        for case in cases:
            if args.only and args.only not in case.name:
                continue
            r = run_case(case, args.limit, tmp)
            results.append(r)
            print(f"[{r.outcome:>10}] c{r.cls} {r.name} ({r.wall_s:.1f} s): {r.detail or r.message}", flush=True)
    counts = Counter(r.outcome for r in results)
    by_class = {str(c): dict(Counter(r.outcome for r in results if r.cls == c)) for c in sorted({r.cls for r in results})}
    payload = {
        **provenance(),
        "label": args.label,
        "seed": args.seed,
        "cases": len(results),
        "counts": dict(counts),
        "by_class": by_class,
        "wall_s": round(time.perf_counter() - t0, 1),
        "results": [r.__dict__ for r in results],
    }
    write_text_atomic(args.out, json.dumps(payload, indent=2) + "\n")
    print(json.dumps({"cases": len(results), "counts": dict(counts), "by_class": by_class}))


if __name__ == "__main__":
    main_script()
