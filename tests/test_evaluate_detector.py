"""`videodrive perceive --evaluate --detector MODEL.onnx`: a user's detector evaluated as the real stack's one."""

from __future__ import annotations

import json

import numpy as np
from helpers import onnx_models

from videodrive.bench.cli import main


def test_a_given_detector_is_the_one_evaluated(tmp_path, session_cache, capsys):
    data = tmp_path / "data"
    cache = ["--cache-dir", str(session_cache)]
    assert main(["synth", "--scenario", "straight-day", "--frames", "20", "--quiet", "-o", str(data / "videos" / "clip.mp4"), *cache]) == 0
    rows = np.stack([onnx_models.yolo_row(0.5, 0.6, 0.2, 0.2, 19, 0.9)])  # a cow ahead in every frame
    model = onnx_models.constant_detector(tmp_path / "my-detector.onnx", rows)
    report = tmp_path / "out" / "perception.md"
    args = ["perceive", "--evaluate", "--data", str(data), "--frames", "10", "--scenarios", "straight-day",
            "--workers", "1", "--no-progress", "--report", str(report), *cache]
    assert main([*args, "--detector", str(model)]) == 0
    results = json.loads((report.parent / "perception" / "results.json").read_text())
    assert results["main_detector"] == "my-detector" and list(results["models"]) == ["my-detector"]
    assert list(results["synthetic"]["straight-day"]["detectors"]) == ["my-detector"]
    near = results["near_cars"]["clip.mp4"]
    assert near["one"] == near["frames"]  # the constant box is in every frame of the real stack's cache
    text = report.read_text()
    assert "`my-detector` (the detector given with --detector) for objects" in text


def test_a_missing_detector_is_one_error_before_any_work(tmp_path, capsys):
    (tmp_path / "data" / "videos").mkdir(parents=True)
    report = tmp_path / "out" / "perception.md"
    code = main(["perceive", "--evaluate", "--data", str(tmp_path / "data"), "--detector", str(tmp_path / "nope.onnx"),
                 "--report", str(report), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--detector" in err and "nope.onnx: no such file" in err
    assert not report.parent.exists()
