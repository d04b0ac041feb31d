"""The ablation runner on a tiny grid: numbers, cache, backends, deduplication, cropping."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mario_fg.ablate import AblateConfig, run_ablation, run_grid
from mario_fg.ablate.backends import run_all
from mario_fg.ablate.config import BENCHMARK
from mario_fg.ablate.jobs import Job, canonical_job
from mario_fg.ablate.runner import grid_cells
from mario_fg.ablate.sequences import Sequence, crop_recording, split_sequences
from mario_fg.ablate.task import Task, run_task
from mario_fg.data.h5format import save_recording
from mario_fg.data.trajectory import ground_truth_trajectory
from mario_fg.errors import InputError
from mario_fg.eval import evaluate_trajectories
from mario_fg.nets.registry import base_model
from mario_fg.pipeline import EstimatorSpec, estimate
from mario_fg.sim import default_recording

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench(tmp_path_factory) -> Path:
    """A one-recording benchmark folder: a 20 s simulated walk (seed 3) as the test split."""
    root = tmp_path_factory.mktemp("bench")
    save_recording(default_recording(duration=20.0, seed=3), root / "test" / "walk3.h5")
    (root / "test_list.txt").write_text("test/walk3\n")
    return root


def tiny(bench: Path, tmp_path: Path, **kw) -> AblateConfig:
    base = AblateConfig(variants=("network",), backbones=("tlio",), sensor_sets=("base",), ablation_models=(), root=str(bench),
                        duration=12.0, backend="serial", workers=1, cache_dir=str(tmp_path / "cache"), out=str(tmp_path / "ablation"),
                        figures=str(tmp_path / "figures"), progress=False)
    return replace(base, **kw)


def test_table_equals_evaluate_trajectories(bench, tmp_path):
    cfg = tiny(bench, tmp_path)
    record = run_ablation(cfg, "test", figures=False)
    agg = record["cells"]["table1"]["network"]["tlio"]["base"]["aggregate"]
    rec = Sequence("walk3", str(bench / "test" / "walk3.h5"), 12.0).load()
    ref = evaluate_trajectories(estimate(rec, EstimatorSpec("network", "base", "tlio", init_from_truth=True)).trajectory, ground_truth_trajectory(rec.ground_truth)).metrics
    for key in ("ate", "ate_h", "ate_v", "rte_1s", "rte_5s", "drift_pct"):
        assert agg[key]["mean"] == pytest.approx(ref[key], rel=1e-9)
        assert agg[key]["std"] == 0.0 and agg[key]["n"] == 1
    text = Path(f"{cfg.out}.md").read_text()
    assert f"| tlio Base | {ref['ate']:.2f} ± 0.00 | " in text
    assert json.loads(Path(f"{cfg.out}.json").read_text())["cells"]["table1"]["network"]["tlio"]["base"]["n_ok"] == 1


def test_sensor_start_reads_no_truth_and_is_scored_yaw_aligned(bench, tmp_path):
    cfg = tiny(bench, tmp_path, init_from_truth=False)
    record = run_ablation(cfg, "test", figures=False)
    agg = record["cells"]["table1"]["network"]["tlio"]["base"]["aggregate"]
    rec = Sequence("walk3", str(bench / "test" / "walk3.h5"), 12.0).load()
    gt = ground_truth_trajectory(rec.ground_truth)
    est = estimate(rec, EstimatorSpec("network", "base", "tlio")).trajectory
    ref, unaligned = evaluate_trajectories(est, gt, "yaw").metrics, evaluate_trajectories(est, gt).metrics
    assert agg["ate"]["mean"] == pytest.approx(ref["ate"], rel=1e-9) and ref["ate"] < unaligned["ate"]
    assert "after yaw + translation alignment (every estimator starts from the sensors" in Path(f"{cfg.out}.md").read_text()
    truth_start = run_ablation(replace(cfg, init_from_truth=True), "test", figures=False)
    assert truth_start["timing"]["computed_this_run"] == 1  # the two starts are different cache cells


def test_cache_skips_done_cells_and_retries_na(bench, tmp_path):
    cfg = tiny(bench, tmp_path, ablation_models=("tlio-not-shipped",))
    first = run_grid(cfg)
    assert first.computed == 3  # network tlio base, the tlio-all reference, the unknown model
    assert first.results["network_tlio_all_tlio-not-shipped"][0]["status"] == "n/a"
    again = run_grid(cfg)
    assert again.computed == 1  # only the n/a cell is retried
    assert again.results["network_tlio_base"] == first.results["network_tlio_base"]
    next(Path(cfg.cache_dir).glob("network_tlio_base--*.json")).unlink()
    cached_only = run_grid(replace(cfg, compute=False))
    assert cached_only.computed == 0 and cached_only.results["network_tlio_base"][0]["status"] == "pending"
    assert run_grid(cfg).computed == 2
    stale = next(Path(cfg.cache_dir).glob("network_tlio_base--*.json"))
    record = json.loads(stale.read_text())
    record["weights"][base_model("tlio")]["sha1"] = "0" * 40  # as if computed with other weights
    stale.write_text(json.dumps(record))
    assert run_grid(cfg).computed == 2


@pytest.mark.slow
def test_process_pool_equals_serial(bench):
    """Slow: two spawned workers import torch and gtsam (~10-25 s on a loaded machine)."""
    seq = Sequence("walk3", str(bench / "test" / "walk3.h5"), 6.0)
    tasks = [Task(Job("network", "base", "tlio"), seq, 10.0), Task(Job("network", "base", "eqnio"), seq, 10.0)]
    serial = dict(run_all(run_task, tasks, "serial"))
    pooled = dict(run_all(run_task, tasks, "process", workers=2))
    for t in tasks:
        assert serial[t]["status"] == "ok"
        assert serial[t]["metrics"] == pooled[t]["metrics"]
        assert serial[t]["rte_5s_errors"] == pooled[t]["rte_5s_errors"]


def test_ray_backend_errors_clearly_without_ray(bench):
    tasks = [Task(Job("network", "base", "tlio"), Sequence("walk3", str(bench / "test" / "walk3.h5"), 6.0), 10.0)]
    if importlib.util.find_spec("ray") is None:
        with pytest.raises(InputError, match="needs the 'ray' package"):
            list(run_all(run_task, tasks, "ray", workers=1))
    else:
        (_, result), = run_all(run_task, tasks, "ray", workers=1)
        assert result["metrics"] == run_task(tasks[0])["metrics"]


def test_bad_backend_and_workers():
    with pytest.raises(InputError, match="unknown backend"):
        list(run_all(run_task, [], "mpi"))
    with pytest.raises(InputError, match="workers"):
        list(run_all(run_task, [], "process", workers=0))


def test_identical_cells_share_one_job():
    base = {canonical_job(v, "tlio", "base") for v in ("network-fused", "graph-fused", "hybrid")}
    assert base == {Job("graph-fused", "base", "tlio")}
    assert canonical_job("network-fused", "tlio", "pose") == Job("network-fused", "pose", "tlio")
    assert canonical_job("graph-fused", "tlio", "pose") == Job("graph-fused", "pose", "tlio")  # gait cues
    assert canonical_job("hybrid", "ronin", "all") == Job("hybrid", "all", "ronin")
    assert canonical_job("network", "airio", "base") == Job("network", "base", "airio")
    table1, ablation = grid_cells(AblateConfig())
    assert len(table1) == 4 * 4 * 6
    assert len(set(table1.values())) == 4 * (6 + 1 + 5 + 5 + 5)  # network; +Base shared by the graph variants; 5 more each
    assert set(ablation) == {"tlio-all", "tlio-all-early", "tlio-all-xattn", "tlio-all-gravity"}


def test_crop_recording_cuts_every_stream(bench):
    rec = Sequence("walk3", str(bench / "test" / "walk3.h5")).load()
    t_end = rec.imu.t[0] + 5.0
    cut = crop_recording(rec, t_end)
    assert cut.duration == pytest.approx(5.0, abs=0.01)
    for s in cut.streams().values():
        assert s.t[-1] <= t_end and len(s.t) > 0
    assert cut.ground_truth.t[-1] <= t_end and len(cut.ground_truth.p) == len(cut.ground_truth.t)
    np.testing.assert_array_equal(cut.imu.gyro, rec.imu.gyro[: len(cut.imu.t)])


def test_split_sequences_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="test_list.txt"):
        split_sequences(tmp_path)
    (tmp_path / "test_list.txt").write_text("test/missing\n")
    with pytest.raises(InputError, match="missing"):
        split_sequences(tmp_path)


def test_benchmark_is_the_training_data():
    spec = importlib.util.spec_from_file_location("train_shipped", REPO / "scripts" / "train_shipped.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for key in ("root", "sim_subjects", "sim_recordings_per_subject", "sim_duration", "sim_seed"):
        assert getattr(BENCHMARK, key) == getattr(mod.DATA, key)


def test_split_sequences_per_subject_keeps_the_first_of_each_person(tmp_path):
    names = ["subj007_seed100700_office", "subj007_seed100701_mixed", "subj008_seed100800_mixed", "subj008_seed100801_walk", "subj010_seed101000_stairs"]
    (tmp_path / "test").mkdir()
    for n in names:
        (tmp_path / "test" / f"{n}.h5").write_bytes(b"")
    (tmp_path / "test_list.txt").write_text("".join(f"test/{n}\n" for n in names))
    assert [s.name for s in split_sequences(tmp_path, per_subject=1)] == [names[0], names[2], names[4]]
    assert [s.name for s in split_sequences(tmp_path, count=2, per_subject=1)] == [names[0], names[2]]
    assert len(split_sequences(tmp_path)) == 5


def test_ablation_models_none_means_no_ablation_table(monkeypatch, tmp_path):
    import mario_fg.ablate as ablate_pkg
    from mario_fg.cli import main

    seen = {}

    def fake_run(cfg, command, figures):
        seen["cfg"] = cfg
        return {"timing": {"tasks_ok": 0, "tasks": 0, "computed_this_run": 0, "wall_s_this_run": 0.0}}

    monkeypatch.setattr(ablate_pkg, "run_ablation", fake_run)
    for flag in (["--ablation-models", "none"], ["--ablation-models"]):
        assert main(["ablate", *flag, "--out", str(tmp_path / "t"), "--quiet"]) == 0
        assert seen["cfg"].ablation_models == ()
