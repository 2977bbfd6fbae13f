"""Does a trained policy read its state? Its greedy actions at a grid of states of the clip it was tested on.

A learner that drives has to act on where it is: steer back from the edge, turn with the lane. The probe asks a
run's last checkpoint for its deterministic action at ``PROBE_FRAMES`` frames spread evenly over its test clip ×
``PROBE_POSITIONS`` places x evenly inside the lane of each frame (at k/(``PROBE_POSITIONS`` + 1) of the way from
l_lane to r_lane, k = 1 … ``PROBE_POSITIONS``: the outer quarters, where the intelligent rule steers back, too), after speed
``PROBE_SPEED`` and heading ``PROBE_HEADING`` (VideoDrive-v0's :meth:`observation_at`: the recorded view's observation
in that state). A policy that gives one action at all of them holds it whatever it sees; one whose angle changes
with x at a frame steers by where it is there (docs/design.md#the-learned-policies-hold-one-action).

It needs the checkpoints a store keeps beside its runs (``checkpoint.pt``, not committed): :func:`probe_store` probes
every finished learner run that has one on a video env in the recorded view, and the intelligent agent's runs for
reference (the rule needs no checkpoint), and says why it skips the others.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from videodrive.agents import AGENTS, IntelligentAgent, display_name, load_agent, make_agent
from videodrive.bench import replay
from videodrive.bench.env_specs import parse_env_spec
from videodrive.bench.store import ResultStore, Run, RunKey
from videodrive.envs.video_env import VideoDriveEnv

PROBE_FRAMES = 8
PROBE_POSITIONS = 7
PROBE_SPEED = 3
PROBE_HEADING = 90.0


@dataclass(frozen=True)
class Probe:
    """One run's greedy actions ``(speed, angle index)`` at the probe states, frame-major
    (``PROBE_POSITIONS`` consecutive states per frame)."""

    key: RunKey
    actions: tuple[tuple[int, int], ...]

    @property
    def distinct(self) -> int:
        """How many different actions the policy gives over the probe states."""
        return len(set(self.actions))

    @property
    def modal_share(self) -> float:
        """The share of the probe states given the policy's most common action."""
        return Counter(self.actions).most_common(1)[0][1] / len(self.actions)

    @property
    def steers_by_x(self) -> float:
        """The share of the probe frames at which the angle differs between places x."""
        rows = [self.actions[k:k + PROBE_POSITIONS] for k in range(0, len(self.actions), PROBE_POSITIONS)]
        return sum(len({a for _, a in row}) > 1 for row in rows) / len(rows)


def probe_states(env: VideoDriveEnv, frames: int = PROBE_FRAMES, positions: int = PROBE_POSITIONS) -> list[tuple[int, float]]:
    """``(frame, x)`` of the probe: ``frames`` frames spread evenly over the clip being played, ``positions`` places
    evenly inside the lane at each, from 1/(positions + 1) to positions/(positions + 1) of the way from l_lane to
    r_lane."""
    states = []
    shares = np.arange(1, positions + 1) / (positions + 1)
    for frame in np.linspace(0, env.n_frames - 1, frames).round().astype(int):
        left, right = env.lane_edges_at(int(frame))
        states += [(int(frame), float(left + share * (right - left))) for share in shares]
    return states


def probe_policy(act: Callable[[dict[str, np.ndarray]], np.ndarray], env: VideoDriveEnv) -> tuple[tuple[int, int], ...]:
    """``act``'s actions at :func:`probe_states` of ``env`` (its clip bound by a reset)."""
    return tuple(tuple(int(v) for v in act(env.observation_at(frame, x, PROBE_SPEED, PROBE_HEADING)))
                 for frame, x in probe_states(env))


def skip_reason(run: Run) -> str | None:
    """Why :func:`probe_store` cannot probe ``run`` (None: it can)."""
    key = run.key
    reference = key.agent == IntelligentAgent.name
    if not reference and (key.agent not in AGENTS or not AGENTS[key.agent].learns):
        return "not a learner"
    if not run.finished:
        return "not finished"
    if not reference and not run.checkpoint.is_file():
        return "no checkpoint.pt (stores keep them beside their runs, not in git)"
    config = run.config()
    if not parse_env_spec(config.get("env_spec", key.env)).is_clip:
        return "not a video env"
    env_config = config.get("env_config") or {}
    if env_config.get("view", "recorded") != "recorded":
        return f"trained in the {env_config['view']!r} view (the probe reads the recorded one)"
    return None


def probe_run(run: Run, cache_dir: str | os.PathLike[str] | None, data: Path | None) -> Probe | str:
    """The :class:`Probe` of ``run``'s checkpoint on its test env, or why it has none (:func:`skip_reason`)."""
    reason = skip_reason(run)
    if reason is not None:
        return reason
    config = run.config()
    env = replay.replay_env(config.get("env_spec", run.key.env), config.get("env_config") or {}, cache_dir, data)
    try:
        clip = env.unwrapped
        clip.reset()
        if run.key.agent == IntelligentAgent.name:  # the rule, for reference: it needs no checkpoint
            agent = make_agent(run.key.agent, env, seed=run.key.seed)
        else:
            agent = load_agent(run.key.agent, run.checkpoint, env)
        return Probe(run.key, probe_policy(lambda obs: agent.predict(obs, deterministic=True), clip))
    finally:
        env.close()


def probe_store(root: str | os.PathLike[str], cache_dir: str | os.PathLike[str] | None = None,
                data: Path | None = None) -> tuple[list[Probe], Counter[str]]:
    """Every probe-able run of the store at ``root`` probed, and how many runs were skipped for each reason."""
    probes, skipped = [], Counter()
    for run in ResultStore(root).runs():
        result = probe_run(run, cache_dir, data)
        if isinstance(result, Probe):
            probes.append(result)
        else:
            skipped[result] += 1
    return probes, skipped


def probe_table(probes: Sequence[Probe]) -> list[str]:
    """A markdown table: per env and agent, the runs probed, how many give one action at every probe state, the mean
    number of distinct actions and the mean share of frames where the angle changes with x."""
    lines = ["| env | agent | runs probed | one action at every state | distinct actions (mean) | "
             "frames where the angle changes with x (mean) |", "|---|---|---|---|---|---|"]
    cells: dict[tuple[str, str], list[Probe]] = {}
    for p in probes:
        cells.setdefault((p.key.env, p.key.agent), []).append(p)
    for (env, agent), group in sorted(cells.items(), key=lambda item: (item[0][0], list(AGENTS).index(item[0][1]))):
        lines.append(f"| {env} | {display_name(agent)} | {len(group)} | {sum(p.distinct == 1 for p in group)} | "
                     f"{np.mean([p.distinct for p in group]):.1f} | {np.mean([p.steers_by_x for p in group]):.2f} |")
    return lines


__all__ = ["PROBE_FRAMES", "PROBE_HEADING", "PROBE_POSITIONS", "PROBE_SPEED", "Probe", "probe_policy",
           "probe_run", "probe_states", "probe_store", "probe_table", "skip_reason"]
