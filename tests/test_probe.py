"""`videodrive probe` (bench/probe.py): a policy's greedy actions at a grid of states of its clip, to tell a policy
that acts on where it is from one that holds one action whatever it sees."""

from __future__ import annotations

import numpy as np
from helpers.report_store import CLIP, CLIP_CONFIG, add_run, play_test_episode

from videodrive.agents import IntelligentAgent, make_agent
from videodrive.bench import probe
from videodrive.bench.cli import main
from videodrive.bench.harness import make_env
from videodrive.bench.store import ResultStore, RunKey


def test_the_intelligent_rule_steers_by_x_and_a_constant_policy_does_not(session_cache):
    env = make_env(CLIP, "test", session_cache, **CLIP_CONFIG)
    clip = env.unwrapped
    clip.reset()
    states = probe.probe_states(clip)
    assert len(states) == probe.PROBE_FRAMES * probe.PROBE_POSITIONS
    for frame, x in states:  # every place inside the lane of its frame
        left, right = clip.lane_edges_at(frame)
        assert left < x < right
    rule = IntelligentAgent(clip, seed=0)
    steered = probe.Probe(RunKey(CLIP, "intelligent", "-", 0), probe.probe_policy(rule.predict, clip))
    assert steered.distinct > 1 and steered.steers_by_x > 0  # it steers back from the outer quarters of the lane
    held = probe.Probe(RunKey(CLIP, "pg-ma", "fast", 0), probe.probe_policy(lambda obs: np.array([3, 8]), clip))
    assert held.distinct == 1 and held.modal_share == 1.0 and held.steers_by_x == 0.0
    # The probe's observation is the one the env hands the policy in that state, and leaves the env's state alone.
    obs, _ = env.reset()
    assert np.array_equal(clip.observation_at(0, clip._x, 0, 90.0)["scalars"], obs["scalars"])
    env.close()


def test_probe_store_probes_the_learners_with_a_checkpoint_and_says_why_it_skips_the_rest(tmp_path, session_cache, capsys):
    store = ResultStore(tmp_path / "store")
    store.create()
    for agent, seed in (("pg-ma", 0), ("pg-ma", 1), ("intelligent", 0), ("random", 0)):
        test, config = play_test_episode(CLIP, CLIP_CONFIG, "random", seed, session_cache)
        add_run(store, CLIP, agent, seed, env_config=config, rewards=[0.0], test=test)
    env = make_env(CLIP, "train", session_cache, **CLIP_CONFIG)
    agent = make_agent("pg-ma", env.unwrapped, seed=0, preset="fast", episodes_per_update=1)
    agent.learn(total_episodes=1)
    agent.save(store.run(RunKey(CLIP, "pg-ma", "fast", 0)).checkpoint)
    env.close()

    probes, skipped = probe.probe_store(store.root, session_cache)
    assert [(p.key.agent, p.key.seed) for p in probes] == [("intelligent", 0), ("pg-ma", 0)]
    assert len(probes[1].actions) == probe.PROBE_FRAMES * probe.PROBE_POSITIONS
    assert skipped == {"not a learner": 1, "no checkpoint.pt (stores keep them beside their runs, not in git)": 1}
    table = probe.probe_table(probes)
    assert table[2].startswith(f"| {CLIP} | PG-MA | 1 | ") and table[3].startswith(f"| {CLIP} | Intelligent | 1 | 0 |")

    assert main(["probe", "--results", str(store.root), "--cache-dir", str(session_cache)]) == 0
    out = capsys.readouterr().out
    assert "2 run(s) probed" in out and "| PG-MA | 1 |" in out and "skipped 1 run(s): not a learner" in out
    assert main(["probe", "--results", str(tmp_path / "nothing")]) == 2
    assert "no result store at" in capsys.readouterr().err
