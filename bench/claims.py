"""The paper's §7 claims, checked on a result store's :class:`~videodrive.bench.tables.Grid`: ``claims.md``.

Each claim is tested on the reward, as the paper states it, and on the driving score (how far and how well the
episodes drove, :mod:`videodrive.bench.driving_tables`), with one-sided Welch tests over seeds; one claim more asks
whether the learners drive the test video as far as the intelligent agent. Each gets a verdict, reproduced / not
reproduced / inconclusive, with its test and every comparison's numbers.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.agents import IntelligentAgent, display_name, ma_sa_pairs, paper_learners
from videodrive.bench import closed_loop_tables
from videodrive.bench import driving_tables as dt
from videodrive.bench import stats
from videodrive.bench.env_specs import env_label
from videodrive.bench.tables import ALPHA, BASELINES, Grid, generalisation_envs, header, per_seed_unseen_clip

@dataclass
class Verdict:
    """A claim's verdict on :attr:`basis` (the reward, for the paper's claims) with its test and evidence, and the
    same claim's verdict on the driving score (None for a claim tested on one measure only)."""

    claim: str
    verdict: str
    test: str
    lines: list[str]
    driving_verdict: str | None = None
    driving_test: str = ""
    driving_lines: list[str] = field(default_factory=list)
    basis: str = "the reward"


def verdict_of(comparisons: Sequence[tuple[str, stats.Comparison]]) -> str:
    """reproduced / not reproduced / inconclusive from one-sided tests of "a beats b" over (env, pair)s.

    Reproduced: significant in at least half the comparisons that could be tested and significantly reversed in
    none; not reproduced: significantly reversed in at least half, or reversed somewhere and confirmed nowhere;
    otherwise (or with nothing testable) inconclusive.
    """
    tested = [c for _, c in comparisons if c.p_greater is not None]
    if not tested:
        return "inconclusive"
    confirmed = sum(c.p_greater < ALPHA for c in tested)
    reversed_ = sum(c.p_less < ALPHA for c in tested)
    if confirmed * 2 >= len(tested) and reversed_ == 0:
        return "reproduced"
    if reversed_ * 2 >= len(tested) or (reversed_ and not confirmed):
        return "not reproduced"
    return "inconclusive"


def _describe(label: str, c: stats.Comparison) -> str:
    p = "untestable (fewer than 2 seeds or no variance)" if c.p_greater is None else f"p(>) = {c.p_greater:.3g}, p(<) = {c.p_less:.3g}"
    return f"- {label}: {c.a_mean:.3f} vs {c.b_mean:.3f}; {p}"


def _pairwise(grid: Grid, pairs: Iterable[tuple[str, str]], score,
              envs: Sequence[str] | None = None) -> list[tuple[str, stats.Comparison]]:
    """Each pair's :func:`stats.compare` of ``score(env, agent)`` per env of ``envs`` (default: the grid's), where
    both sides have a score."""
    out = []
    for env in grid.envs if envs is None else envs:
        for a, b in pairs:
            sa, sb = score(env, a), score(env, b)
            if sa and sb:
                out.append((f"{env_label(env)}: {display_name(a)} vs {display_name(b)}", stats.compare(sa, sb)))
    return out


def step_rewards_in(test: dict[str, Any], ranges_key: str) -> list[float]:
    """The per-step rewards of a test episode on the frames inside ``test[ranges_key]`` (``unseen_frames``: the
    test chunks' frames in no train chunk; ``seen_frames``: the train chunks' frames)."""
    ranges = test.get(ranges_key) or []
    inside = lambda f: any(lo <= f < hi for lo, hi in ranges)  # noqa: E731
    return [float(r) for f, r in zip(test.get("step_frames", []), test.get("step_rewards", [])) if inside(int(f))]


def on_driving_score(test: str, groups: Sequence[tuple[str | None, Sequence[tuple[str, stats.Comparison]]]],
                     missing: str) -> dict[str, Any]:
    """A claim's driving-score verdict (:class:`Verdict`'s ``driving_*`` fields): the
    claim's own verdict rule (:func:`verdict_of`) over every comparison of ``groups``
    (each a heading, or None, and its comparisons), inconclusive with ``missing`` as its reason when the store
    gives no driving score to compare."""
    comparisons = [c for _, group in groups for c in group]
    if not comparisons:
        return {"driving_verdict": "inconclusive", "driving_test": test,
                "driving_lines": [f"- no driving score to compare: {missing}"]}
    lines: list[str] = []
    for heading, group in groups:
        lines += ([heading] if heading else []) + [_describe(label, c) for label, c in group]
    return {"driving_verdict": verdict_of(comparisons), "driving_test": test, "driving_lines": lines}


def route_verdict(comparisons: Sequence[tuple[str, stats.Comparison]]) -> str:
    """The verdict of "the learners drive as far as the intelligent agent" from one-sided tests of learner
    against intelligent: reproduced when no learner is significantly short of it anywhere, not reproduced when
    learners are significantly short in at least half the comparisons that could be decided, else (or with
    nothing decided) inconclusive. Sides without variance (every seed the same, ≥ 2 seeds each: a learner at 0 on
    every seed against an intelligent agent at 1 on every seed) are decided by their values."""
    decided = [c.p_less < ALPHA if c.p_less is not None else c.a_mean < c.b_mean
               for _, c in comparisons if c.p_less is not None or c.constant]
    if not decided:
        return "inconclusive"
    short = sum(decided)
    if short == 0:
        return "reproduced"
    return "not reproduced" if short * 2 >= len(decided) else "inconclusive"


def claims(grid: Grid) -> list[Verdict]:
    """Each claim of §7 tested on the reward and on the driving score, and whether the learners drive the test
    video as far as the intelligent agent (:mod:`videodrive.bench.driving_tables`)."""
    window = grid.window
    final, auc = grid.per_seed_final, grid.per_seed_auc
    ds_final = lambda env, agent: dt.per_seed_train_final(grid, env, agent)  # noqa: E731
    ds_auc = lambda env, agent: dt.per_seed_train_auc(grid, env, agent)  # noqa: E731
    ds_test = lambda env, agent: dt.per_seed_test(grid, env, agent)  # noqa: E731
    pairs, learners = ma_sa_pairs(), paper_learners()
    a2c_pairs = [("pg-ma", "a2c-ma"), ("pg-sa", "a2c-sa"), ("dueling-dqn-sa", "a2c-sa")]
    base_pairs = [(l, b) for l in learners for b in BASELINES]
    # The training claims' driving side reads the training logs' driving score; a store whose logs hold none (made
    # before they recorded it) is tested on its test episodes' driving score instead, and says so.
    logged = bool(_pairwise(grid, pairs + a2c_pairs + base_pairs, ds_final))
    ds_better = ds_final if logged else ds_test
    ds_window = (f"the same test with the driving score in place of the reward: Welch's t-test (one-sided, α = {ALPHA}) "
                 f"over seeds, per env, of the mean driving score over the last {window} training episodes" if logged else
                 f"the training logs hold no driving score, so the test episode's driving score in place of the reward: "
                 f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per env, of the driving score of the test episode "
                 "(the whole video from the fixed initialisation; a simulator's fixed-seed episode)")
    missing = dt.NO_TRAIN_METRICS if logged else f"{dt.NO_TRAIN_METRICS}, and for the test episodes {dt.NO_TEST_METRICS}"
    out = []
    better = _pairwise(grid, pairs, final)
    faster = _pairwise(grid, pairs, auc)
    out.append(Verdict(
        "Multi-agent learns faster and better than single-agent, for PG and for A2C",
        verdict_of(better + faster),
        f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per env, of the mean reward over the last {window} training "
        "episodes (better) and over all training episodes (faster: the area under the learning curve)",
        ["better:"] + [_describe(l, c) for l, c in better] + ["faster:"] + [_describe(l, c) for l, c in faster],
        **on_driving_score(f"{ds_window} (better) and over all training episodes (faster)" if logged else
                           f"{ds_window} (better; with no training log of the driving score, no test of faster)",
                           [("better:", _pairwise(grid, pairs, ds_better))]
                           + ([("faster:", _pairwise(grid, pairs, ds_auc))] if logged else []),
                           missing)))
    beat_a2c = _pairwise(grid, a2c_pairs, final)
    out.append(Verdict(
        "PG and Dueling DQN beat A2C", verdict_of(beat_a2c),
        f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per env, of the mean reward over the last {window} training episodes",
        [_describe(l, c) for l, c in beat_a2c],
        **on_driving_score(ds_window, [(None, _pairwise(grid, a2c_pairs, ds_better))], missing)))
    beat_base = _pairwise(grid, base_pairs, final)
    out.append(Verdict(
        "The learners beat the random and the intelligent agent", verdict_of(beat_base),
        f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per env, of the mean reward over the last {window} training episodes",
        [_describe(l, c) for l, c in beat_base],
        **on_driving_score(ds_window, [(None, _pairwise(grid, base_pairs, ds_better))], missing)))

    def per_frame(env: str, agent: str, ranges_key: str) -> list[float]:
        """Each seed's mean step reward of its test episode on the frames of ``ranges_key``."""
        vals = [step_rewards_in(r.test, ranges_key) for r in grid.finished(env, agent) if r.test]
        return [float(np.mean(v)) for v in vals if v]

    def unseen(env: str, agent: str) -> list[float]:
        return per_frame(env, agent, "unseen_frames")

    # Chunks of a road the agent trained on; a collection that holds a whole clip out is Table 3's claim, below.
    chunk_envs = [env for env in grid.envs if env not in generalisation_envs(grid)]
    general = _pairwise(grid, [(l, b) for l in learners for b in BASELINES], unseen, chunk_envs)
    gaps = [(f"{env_label(env)}: {display_name(l)} unseen vs seen frames",
             stats.compare(unseen(env, l), per_frame(env, l, "seen_frames")))
            for env in chunk_envs for l in learners if unseen(env, l) and per_frame(env, l, "seen_frames")]
    verdict = verdict_of(general)
    gap_reversed = sum(c.p_less is not None and c.p_less < ALPHA for _, c in gaps)
    if verdict == "reproduced" and gap_reversed:
        verdict = "not reproduced" if gap_reversed * 2 >= len(gaps) else "inconclusive"
    out.append(Verdict(
        "The agents generalise to unseen test chunks", verdict,
        f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per env with chunks, of the mean step reward of the test "
        "episode on the frames of the unseen test chunks (in no train chunk): each learner against the random and the "
        "intelligent agent on the same frames; and the generalisation gap, each learner's mean step reward on those "
        "unseen frames against the frames its train chunks cover (a gap significant in at least half the learners "
        "and envs makes the claim not reproduced, in fewer inconclusive). Collections that hold a whole clip out are "
        "left to the next claim (Table 3)",
        ([_describe(l, c) for l, c in general] or ["- no test episode with unseen test chunks in the store"])
        + ["generalisation gap (unseen vs seen frames):"]
        + ([_describe(l, c) for l, c in gaps] or ["- no test episode records its seen frames (a store made before test "
                                                   "episodes recorded their seen frames), or each played a clip held out whole"]),
        **on_driving_score(
            f"the test episode's driving score in place of the reward: Welch's t-test (one-sided, α = {ALPHA}) over "
            "seeds, per env with chunks, of the driving score of the whole test episode, each learner against the "
            "random and the intelligent agent (the score is one number for the episode, so it covers the train "
            "chunks' frames too and gives no generalisation gap)",
            [(None, _pairwise(grid, base_pairs, ds_test, chunk_envs))], dt.NO_TEST_METRICS)))
    if generalisation_envs(grid):
        unseen_clip = _pairwise(grid, [(l, b) for l in learners for b in BASELINES],
                                lambda env, agent: per_seed_unseen_clip(grid, env, agent))
        out.append(Verdict(
            "A learner trained on other clips beats random and intelligent on an unseen one", verdict_of(unseen_clip),
            f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per held-out clip (Table 3), of the test reward per "
            "100 frames of the clip no training episode saw: each learner against the random and the intelligent agent",
            [_describe(l, c) for l, c in unseen_clip] or ["- no learner and baseline both tested on a held-out clip"],
            **on_driving_score(
                f"the test episode's driving score in place of the reward: Welch's t-test (one-sided, α = {ALPHA}) "
                "over seeds, per held-out clip, of the driving score of the test episode on the clip no training "
                "episode saw: each learner against the random and the intelligent agent",
                [(None, _pairwise(grid, base_pairs, ds_test, generalisation_envs(grid)))], dt.NO_TEST_METRICS)))
    videos = dt.video_envs(grid)
    far = _pairwise(grid, [(l, IntelligentAgent.name) for l in learners],
                    lambda env, agent: dt.per_seed_test(grid, env, agent, "route_completion"), videos)
    out.append(Verdict(
        "The learners drive the test video as far as the intelligent agent", route_verdict(far),
        f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per video env, of the test episode's route completion "
        "(the share of the video ahead of the fixed initialisation that it covered), each learner against the "
        "intelligent agent for learner < intelligent: reproduced when no learner is significantly short of the "
        "intelligent agent in any env, not reproduced when learners are significantly short in at least half the "
        "(env, learner) comparisons that could be decided (sides without variance are decided by their values), "
        "else (or with none decided) inconclusive. Not a claim of "
        "the paper: it checks whether a learner's reward comes with driving the road",
        [_describe(l, c) for l, c in far] or [
            f"- no learner and intelligent agent both have a test route completion: {dt.NO_TEST_METRICS}" if videos
            else "- no env of this store plays a video"],
        basis="the test route completion"))
    if closed_loop_tables.applies(grid):
        out.append(closed_loop_claim(grid))
    return out


#: The mean closed-loop route completion at which the closed-loop claim counts a learner as driving.
DRIVES = 0.9


def closed_loop_claim(grid: Grid) -> Verdict:
    """"A policy learned on recorded video drives when the world answers": each paper learner trained on a
    synthetic scenario's recorded clip, its test route completion (and driving score) in the closed loop of that
    world against on the clip (closed_loop.md), by :func:`route_verdict`'s rule."""
    rule = (f"reproduced when no learner's closed-loop value is significantly below its recorded-clip value in any "
            f"scenario and every learner's mean closed-loop route completion is at least {DRIVES} (it drives), not "
            "reproduced when the value is significantly below in at least half the (scenario, learner) comparisons "
            "that could be decided (sides without variance are decided by their values) or the mean closed-loop "
            f"route completion is under {DRIVES} in at least half of them, else (or with none decided) inconclusive")
    far = closed_loop_tables.gap_comparisons(grid, "route_completion")
    well = closed_loop_tables.gap_comparisons(grid, "driving_score")
    short = sum(c.a_mean < DRIVES for _, c in far)

    def verdict(comparisons: Sequence[tuple[str, stats.Comparison]]) -> str:
        gap = route_verdict(comparisons)
        if not far or gap == "not reproduced" or short * 2 >= len(far):
            return "not reproduced" if far else gap
        return "inconclusive" if short or gap == "inconclusive" else "reproduced"

    return Verdict(
        "A policy learned on recorded video drives when the world answers", verdict(far),
        f"Welch's t-test (one-sided, α = {ALPHA}) over seeds, per synthetic scenario and paper learner, of the route "
        "completion of the test episode played in the closed loop of the scenario's world (SynthLoop-v0) against "
        "the same policies' test episode on the recorded clip they were trained on, for closed < recorded: " + rule +
        ". Not a claim of the paper: it asks what the open loop of a video env hides",
        [_describe(l, c) for l, c in far] or ["- no learner tested both on a recorded clip and in its closed loop"],
        driving_verdict=verdict(well) if well else "inconclusive",
        driving_test="the same test and rule with the driving score in place of the route completion",
        driving_lines=[_describe(l, c) for l, c in well] or [f"- no driving score to compare: {dt.NO_TEST_METRICS}"],
        basis="the closed-loop route completion")


def write_claims(grid: Grid, out: Path) -> Path:
    parts = ["# The paper's §7 claims, checked on the result store", "", header(grid, "the claims of §7."), ""]
    for v in claims(grid):
        driving = f", **{v.driving_verdict}** on the driving score" if v.driving_verdict else ""
        parts += [f"## {v.claim}: **{v.verdict}** on {v.basis}{driving}", "", f"Test: {v.test}.", "", *v.lines, ""]
        if v.driving_verdict:
            parts += [f"Driving-score test: {v.driving_test}.", "", *v.driving_lines, ""]
    parts.append("A verdict is *reproduced* when the one-sided test is significant in at least half of the comparisons "
                 "that could be tested and significantly reversed in none, *not reproduced* when it is significantly "
                 "reversed in at least half (or reversed somewhere and confirmed nowhere), else *inconclusive*. The "
                 "driving-score verdict applies the same rule with the driving score (how far and how well an episode "
                 "drove, in [0, 1]; driving_test.md, driving_train.md) in place of the reward, and is inconclusive, "
                 "saying why, where the store gives no driving score. The route-completion claim states its own rule.")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "claims.md"
    path.write_text("\n".join(parts) + "\n")
    return path



__all__ = ["Verdict", "claims", "closed_loop_claim", "verdict_of", "write_claims"]
