"""``mario-fg demo``: bad options are one-line errors; the demo runs end to end (slow)."""

from __future__ import annotations

import json
import math

import pytest

from mario_fg.cli import main
from mario_fg.commands.demo import DEMO_RUNS


@pytest.mark.parametrize(
    "args, message",
    [(["--seed", "-1"], "--seed"), (["--duration", "nan"], "finite"), (["--duration", "inf"], "finite"),
     (["--duration", "5"], "out of range"), (["--scenario", "moon"], "invalid choice")],
)
def test_bad_options_are_one_line_errors(tmp_path, capsys, args, message):
    assert main(["demo", *args, "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
@pytest.mark.parametrize("protocol", [[], ["--init-from-truth"]])
def test_demo_runs_every_estimator(tmp_path, capsys, protocol):
    out = tmp_path / "demo"
    assert main(["demo", "--duration", "12", "--no-plot", "--out", str(out), *protocol]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {label for label, *_ in DEMO_RUNS} | {"_source"}
    assert metrics["_source"]["alignment"] == ("none" if protocol else "yaw")
    assert all(math.isfinite(metrics[label]["ate"]) for label, *_ in DEMO_RUNS)
