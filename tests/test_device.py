"""Where the learners compute: ``--device``, and the device each run records in its config.json."""

from __future__ import annotations

import json

import pytest
import torch

from videodrive.agents import make_agent
from videodrive.agents.learner import device_description
from videodrive.bench import cli


def test_every_agent_names_its_device(session_cache):
    import gymnasium as gym

    import videodrive.envs  # noqa: F401

    env = gym.make("videodrive/VideoDrive-v0", video="synthetic:straight-day", cache_dir=session_cache, w=64).unwrapped
    for name in ("pg-ma", "a2c-ma", "dueling-dqn-sa", "sb3-ppo", "random", "intelligent"):
        assert make_agent(name, env, seed=0, preset="fast").device_name() == "cpu"
    auto = make_agent("pg-ma", env, seed=0, preset="fast", device="auto").device_name()
    assert auto == ("cpu" if not torch.cuda.is_available() else device_description(torch.device("cuda")))
    assert device_description(torch.device("cpu")) == "cpu"
    env.close()


def test_a_run_records_the_device_it_computed_on(tmp_path):
    results = tmp_path / "results"
    args = ["bench", "--profile", "smoke", "--envs", "synthetic:straight-day", "--agents", "pg-ma", "random",
            "--seeds", "1", "--episodes", "1", "--device", "auto", "--results", str(results), "--reports",
            str(tmp_path / "reports"), "--no-progress"]
    assert cli.main(args) == 0
    learner = json.loads(next(results.glob("*/pg-ma/*/seed-0/config.json")).read_text())
    baseline = json.loads(next(results.glob("*/random/*/seed-0/config.json")).read_text())
    assert learner["agent_config"]["device"] == "auto" and learner["profile"]["agent_options"] == {"device": "auto"}
    assert learner["device"] == ("cpu" if not torch.cuda.is_available() else device_description(torch.device("cuda")))
    assert baseline["device"] == "cpu"


@pytest.mark.parametrize("device, message", [
    ("gpu", "--device 'gpu' is no torch device; give cpu, cuda, cuda:N or auto"),
    ("mps", "--device 'mps': the learners run on cpu or cuda"),
    *([("cuda", "--device cuda: torch sees no CUDA device here")] if not torch.cuda.is_available() else []),
])
def test_a_device_that_cannot_run_here_is_refused_before_anything_runs(tmp_path, capsys, device, message):
    results = tmp_path / "results"
    assert cli.main(["bench", "--profile", "smoke", "--device", device, "--results", str(results), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not results.exists()
