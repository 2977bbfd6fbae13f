"""The driving tables, the claims' driving-score verdicts, the replay captions and the README's driving table, on
hand-built grids: each cell's numbers, — wherever the store cannot give a value, and Tables 1 and 2 untouched by the
driving fields."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from videodrive.bench import driving_tables as dt
from videodrive.bench import stats
from videodrive.bench.html_report import claim_views, driving_views, write_html_report
from videodrive.bench.readme import driving_lines, results_block
from videodrive.bench.store import NO_PRESET, ResultStore, RunKey
from videodrive.bench.claims import claims, route_verdict, write_claims
from videodrive.bench.reports import write_summary
from videodrive.bench.tables import BASELINES, MISSING, Grid, RunData, table1, table2

VIDEO, SIM = "synthetic:curved-day", "TorcsOval-v0"
SEEDS = range(5)
N_FRAMES = 627
EPISODES, WINDOW = 20, 10

#: pg-ma's test route completion and driving score per seed.
PG_RC, PG_DS = [0.2, 0.3, 0.4, 0.5, 0.6], [0.1, 0.2, 0.3, 0.2, 0.1]


def metrics(rc: float | None, ds: float | None, speed: float | None = 2.0, per_1000: float | None = 3.0,
            source: str = "recorded") -> dict:
    """A test episode's driving metrics (the keys of envs.driving), None where the store cannot give them."""
    return {"route_completion": rc, "speed": speed, "progress": None, "near_miss": None, "lane_keeping": None,
            "infractions": None if per_1000 is None or speed is None else per_1000 * speed * 50 / 1000,
            "infractions_per_1000": per_1000, "driving_score": ds, "advanced": None if speed is None else speed * 50,
            "available": None, "steps": 50, "termination": "off_road", "source": source}


def episode(env: str, reward: float, last_frame: int = 257, termination: str = "off_road") -> dict:
    """A test.json of 50 steps ending at ``last_frame`` (a video's) or at step 50 (a simulator's)."""
    test = {"reward": reward, "steps": 50, "termination": termination, "step_rewards": [reward / 50] * 50}
    if env == VIDEO:
        test.update(frames=last_frame, step_frames=list(np.linspace(0, last_frame, 51)[1:].astype(int)),
                    video_frames=N_FRAMES)
    else:
        test.update(frames=50, step_frames=list(range(1, 51)))
    return test


def run(env: str, agent: str, seed: int, *, rewards: list[float] | None = None, test: dict | None = None,
        test_driving: dict | None = None, train_driving: dict | None = None) -> RunData:
    preset = NO_PRESET if agent in BASELINES else "fast"
    rewards = rewards if rewards is not None else [float(seed + k) for k in range(EPISODES)]
    return RunData(RunKey(env, agent, preset, seed), "finished", rewards,
                   test if test is not None else episode(env, 10.0 + seed), {}, 1.0,
                   test_driving=test_driving, train_driving=train_driving or {})


def train_log(ds_tail: float, rc_tail: float, gap_at: int | None = None) -> dict:
    """A training log whose first half scores 0 and whose last ``WINDOW`` episodes score ``ds_tail``/``rc_tail``,
    with no value at episode ``gap_at``."""
    ds = [0.0] * (EPISODES - WINDOW) + [ds_tail] * WINDOW
    rc = [0.0] * (EPISODES - WINDOW) + [rc_tail] * WINDOW
    if gap_at is not None:
        ds[gap_at] = rc[gap_at] = None
    return {"driving_score": ds, "route_completion": rc, "speed": [1.0] * EPISODES}


@pytest.fixture(scope="module")
def grid() -> Grid:
    runs = []
    for seed in SEEDS:
        # every metric, every seed
        runs.append(run(VIDEO, "pg-ma", seed, test_driving=metrics(PG_RC[seed], PG_DS[seed]),
                        train_driving=train_log(0.5 + 0.01 * seed, 0.6)))
        # three of five seeds have metrics; one seed's last window has a gap
        runs.append(run(VIDEO, "pg-sa", seed, test_driving=metrics(0.5, 0.4) if seed < 3 else None,
                        train_driving=train_log(0.3, 0.4, gap_at=EPISODES - 1 if seed == 4 else None)))
        # route completion and speed derived from the files, no driving score or infractions
        runs.append(run(VIDEO, "a2c-ma", seed, test_driving=metrics(0.1 * (seed + 1), None, per_1000=None,
                                                                      source="derived")))
        # a store that cannot give any metric: its cell is —
        runs.append(run(VIDEO, "a2c-sa", seed))
        runs.append(run(VIDEO, "intelligent", seed, test=episode(VIDEO, 30.0, N_FRAMES - 1, "end_of_chunk"),
                        test_driving=metrics(1.0, 0.8, speed=3.0, per_1000=0.0), train_driving=train_log(0.7, 0.9)))
        runs.append(run(SIM, "pg-ma", seed, test=episode(SIM, 5.0, termination="collision"),
                        test_driving=metrics(0.3, 0.2, speed=1.25)))
    return Grid(runs, window=WINDOW)


def records(path: Path) -> dict[tuple[str, str], dict[str, str]]:
    with open(path, newline="") as fh:
        return {(r["env"], r["agent"]): r for r in csv.DictReader(fh)}


def md_cells(path: Path) -> dict[tuple[str, str], str]:
    """The markdown table's cells by (row name, column name)."""
    lines = [line for line in path.read_text().splitlines() if line.startswith("| ")]
    columns = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for line in lines[1:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        out.update({(cells[0], col): cell for col, cell in zip(columns[1:], cells[1:])})
    return out


# ---------------------------------------------------------------- the test table
def test_a_test_cell_shows_route_completion_and_driving_score_over_seeds(grid, tmp_path):
    dt.driving_test(grid, tmp_path)
    cell = md_cells(tmp_path / "driving_test.md")[VIDEO, "PG-MA"].split("<br>")
    rc, ds = (stats.summarise_cell([[v] for v in values], 1) for values in (PG_RC, PG_DS))
    assert cell[0] == f"RC 0.40 ± 0.16, IQM 0.40 [{rc.low:.2f}, {rc.high:.2f}]"
    assert cell[1] == f"DS 0.18 ± {np.std(PG_DS, ddof=1):.2f}, IQM {ds.iqm:.2f} [{ds.low:.2f}, {ds.high:.2f}]"
    assert cell[2] == "2.00 frames/step; 3.0 infractions/1,000 frames"
    rec = records(tmp_path / "driving_test.csv")[VIDEO, "PG-MA"]
    assert float(rec["rc_mean"]) == pytest.approx(0.4) and float(rec["rc_iqm_ci_low"]) == pytest.approx(rc.low)
    assert float(rec["ds_std"]) == pytest.approx(np.std(PG_DS, ddof=1))
    assert rec["rc_per_seed"] == "0.200000 0.300000 0.400000 0.500000 0.600000"
    assert rec["seeds"] == "5" and rec["seed_list"] == "0 1 2 3 4" and rec["source"] == "recorded"
    assert float(rec["speed_mean"]) == 2.0 and float(rec["infractions_per_1000_mean"]) == 3.0 and rec["unit"] == "frames"


def test_what_the_store_cannot_give_is_a_dash(grid, tmp_path):
    dt.driving_test(grid, tmp_path)
    cells = md_cells(tmp_path / "driving_test.md")
    assert cells[VIDEO, "A2C-SA"] == MISSING  # test episodes without metrics
    assert cells["TorcsOval (simulator)", "A2C-SA"] == MISSING  # no run at all
    derived = cells[VIDEO, "A2C-MA"].split("<br>")
    assert derived[0].startswith("RC 0.30 ± ") and derived[1] == f"DS {MISSING}"
    assert derived[2] == f"2.00 frames/step; {MISSING} infractions/1,000 frames"
    assert cells[VIDEO, "PG-SA"].endswith("<br>(3 of 5 seeds)")
    recs = records(tmp_path / "driving_test.csv")
    assert recs[VIDEO, "A2C-MA"]["ds_mean"] == "" and recs[VIDEO, "A2C-MA"]["ds_per_seed"] == " ".join([MISSING] * 5)
    assert recs[VIDEO, "A2C-MA"]["source"] == "derived"
    assert recs[VIDEO, "PG-SA"]["rc_per_seed"].split() == ["0.500000"] * 3 + [MISSING] * 2
    intro = (tmp_path / "driving_test.md").read_text()
    assert "videodrive rescore" in intro and "7 without" in intro  # A2C-SA's five, PG-SA's last two


def test_a_simulator_row_advances_in_metres(grid, tmp_path):
    dt.driving_test(grid, tmp_path)
    cell = md_cells(tmp_path / "driving_test.md")["TorcsOval (simulator)", "PG-MA"]
    assert cell.endswith("1.25 m/step; 3.0 infractions/1,000 m")


# ---------------------------------------------------------------- the training table
def test_the_training_cell_is_the_last_window_per_seed_then_over_seeds(grid, tmp_path):
    dt.driving_train(grid, tmp_path)
    cells = md_cells(tmp_path / "driving_train.md")
    per_seed = [0.5 + 0.01 * s for s in SEEDS]
    s = stats.summarise_cell([[v] for v in per_seed], 1)
    assert cells[VIDEO, "PG-MA"].split("<br>")[0] == f"DS 0.52 ± {s.std:.2f}, IQM {s.iqm:.2f} [{s.low:.2f}, {s.high:.2f}]"
    assert cells[VIDEO, "PG-MA"].split("<br>")[1] == "RC 0.60 ± 0.00, IQM 0.60 [0.60, 0.60]"
    assert cells[VIDEO, "PG-SA"].endswith("<br>(4 of 5 seeds)")  # the seed with a gap in its last window left out
    assert cells[VIDEO, "A2C-MA"] == MISSING  # a training log without the metrics
    rec = records(tmp_path / "driving_train.csv")[VIDEO, "PG-MA"]
    assert float(rec["ds_mean"]) == pytest.approx(0.52) and rec["window"] == str(WINDOW)


def test_tables_1_and_2_do_not_change_with_the_driving_fields(grid, tmp_path):
    bare = Grid([dataclasses.replace(r, test_driving=None, train_driving={}) for r in grid.runs], window=grid.window)
    with_fields = table1(grid, tmp_path / "a") + table2(grid, tmp_path / "a")
    without = table1(bare, tmp_path / "b") + table2(bare, tmp_path / "b")
    for a, b in zip(with_fields, without, strict=True):
        assert a.name == b.name and a.read_bytes() == b.read_bytes(), a.name


# ---------------------------------------------------------------- claims
def claims_grid(*, ma_drives_better: bool, learner_rc: float | None, train_driving: bool = True,
                test_driving: bool = True) -> Grid:
    """MA's reward above SA's everywhere; its training driving score above or below; each learner's test route
    completion ``learner_rc`` (± noise) against the intelligent agent's 0.8."""
    rng = np.random.default_rng(0)
    runs = []
    for agent in ("pg-ma", "pg-sa", "a2c-ma", "a2c-sa", "random", "intelligent"):
        ma = agent.endswith("-ma")
        for seed in SEEDS:
            rewards = list(rng.normal(10.0 if ma else 5.0, 0.5, EPISODES))
            ds = list(np.clip(rng.normal(0.6 if ma == ma_drives_better else 0.2, 0.03, EPISODES), 0, 1))
            rc = 0.8 if agent == "intelligent" else (None if learner_rc is None else learner_rc + rng.uniform(-0.05, 0.05))
            runs.append(run(VIDEO, agent, seed, rewards=rewards,
                            test_driving=metrics(rc, 0.5 + rng.uniform(-0.05, 0.05)) if test_driving else None,
                            train_driving={"driving_score": ds} if train_driving else None))
    return Grid(runs, window=WINDOW)


def claim(grid: Grid, start: str):
    (v,) = [v for v in claims(grid) if v.claim.startswith(start)]
    return v


def test_a_claim_is_tested_on_the_reward_and_on_the_driving_score():
    v = claim(claims_grid(ma_drives_better=False, learner_rc=0.8), "Multi-agent learns faster")
    assert v.verdict == "reproduced" and v.driving_verdict == "not reproduced", (v.lines, v.driving_lines)
    assert v.basis == "the reward" and "driving score in place of the reward" in v.driving_test
    assert v.driving_lines[0] == "better:" and "faster:" in v.driving_lines
    v = claim(claims_grid(ma_drives_better=True, learner_rc=0.8), "Multi-agent learns faster")
    assert v.verdict == "reproduced" and v.driving_verdict == "reproduced"


def test_without_a_driving_score_the_driving_verdict_is_inconclusive_and_says_why():
    grid = claims_grid(ma_drives_better=True, learner_rc=None, train_driving=False, test_driving=False)
    for v in claims(grid):
        if v.driving_verdict is None:
            continue
        assert v.driving_verdict == "inconclusive", v.claim
        assert v.driving_lines and v.driving_lines[0].startswith("- no driving score to compare: "), v.driving_lines
    general = claim(grid, "The agents generalise")
    assert "test episode's driving score" in general.driving_test and "rescore" in general.driving_lines[0]
    no_score = claim(grid, "PG and Dueling DQN").driving_lines[0]
    assert "training logs hold no driving metrics" in no_score and "rescore" in no_score
    far = claim(grid, "The learners drive the test video as far")
    assert far.verdict == "inconclusive" and far.driving_verdict is None and "rescore" in far.lines[0]


def test_without_a_training_log_of_the_driving_score_the_training_claims_take_the_test_episodes():
    grid = claims_grid(ma_drives_better=True, learner_rc=0.3, train_driving=False, test_driving=True)
    beat = claim(grid, "The learners beat the random and the intelligent agent")
    assert "training logs hold no driving score, so the test episode's driving score" in beat.driving_test
    assert beat.driving_lines and not beat.driving_lines[0].startswith("- no driving score")
    ma = claim(grid, "Multi-agent learns faster and better")
    assert "no test of faster" in ma.driving_test and "faster:" not in ma.driving_lines


@pytest.mark.parametrize(("learner_rc", "verdict"), [(0.3, "not reproduced"), (0.85, "reproduced")])
def test_the_route_claim_compares_each_learner_with_the_intelligent_agent(learner_rc, verdict):
    v = claim(claims_grid(ma_drives_better=True, learner_rc=learner_rc), "The learners drive the test video as far")
    assert v.verdict == verdict and v.basis == "the test route completion", v.lines
    assert len(v.lines) == 4 and all(" vs Intelligent: " in line for line in v.lines)
    assert "not reproduced when learners are significantly short in at least half" in v.test


def test_the_route_verdict_rule():
    short = stats.Comparison(0.3, 0.8, 0.99, 0.01)
    level = stats.Comparison(0.8, 0.8, 0.5, 0.5)
    untestable = stats.Comparison(0.3, 0.8, None, None)  # fewer than 2 seeds a side
    never_moves = stats.compare([0.0] * 5, [1.0] * 5)  # no variance on either side, every seed short
    assert never_moves.p_less is None and never_moves.constant
    assert route_verdict([("a", level), ("b", level)]) == "reproduced"
    assert route_verdict([("a", short), ("b", level)]) == "not reproduced"  # short in half
    assert route_verdict([("a", short), ("b", level), ("c", level)]) == "inconclusive"
    assert route_verdict([("a", untestable)]) == "inconclusive"
    assert route_verdict([("a", never_moves), ("b", level)]) == "not reproduced"
    assert route_verdict([("a", stats.compare([1.0] * 5, [1.0] * 5))]) == "reproduced"


def test_claims_md_and_the_page_show_both_verdicts(tmp_path):
    grid = claims_grid(ma_drives_better=False, learner_rc=0.3)
    text = write_claims(grid, tmp_path).read_text()
    assert ("## Multi-agent learns faster and better than single-agent, for PG and for A2C: **reproduced** on the "
            "reward, **not reproduced** on the driving score") in text
    assert "Driving-score test: the same test with the driving score in place of the reward" in text
    assert ("## The learners drive the test video as far as the intelligent agent: **not reproduced** on the test "
            "route completion\n") in text
    assert "issue" not in text
    views = {c.claim: c for c in claim_views(grid)}
    assert views["PG and Dueling DQN beat A2C"].driving_verdict is not None
    assert all(not line.startswith("- ") for c in views.values() for line in c.driving_lines)


# ---------------------------------------------------------------- captions
@pytest.mark.parametrize(("test", "driving", "caption"), [
    ({"termination": "off_road", "step_frames": [3, 257], "video_frames": 627, "steps": 2},
     {"route_completion": 0.41, "driving_score": 0.33},
     "left the road at frame 257 of 627; route completion 0.41, driving score 0.33"),
    ({"termination": "collision", "step_frames": [40], "video_frames": 627}, {"route_completion": 0.06,
                                                                              "driving_score": None},
     "collided at frame 40 of 627; route completion 0.06"),
    ({"termination": "rest", "step_frames": [0, 0], "video_frames": 221}, None, "stopped (rest limit) at frame 0 of 221"),
    ({"termination": "end_of_chunk", "step_frames": [626], "video_frames": 627}, {"route_completion": 1.0,
                                                                                  "driving_score": 0.9},
     "drove to the end (frame 626 of 627); route completion 1.00, driving score 0.90"),
    ({"termination": "off_road", "steps": 21, "step_frames": list(range(1, 22))}, None, "left the road at step 21"),
    ({"termination": "end_of_episode", "steps": 40}, None, "drove to the time limit (step 40)"),
])
def test_a_caption_says_how_far_the_episode_got_and_why_it_stopped(test, driving, caption):
    assert dt.episode_outcome(test, driving) == caption


# ---------------------------------------------------------------- the page and the README
def test_the_page_marks_the_best_driving_score_and_captions_the_replays(grid, tmp_path):
    test_view, train_view = driving_views(grid)
    (video_row,) = [row for row in test_view.rows if row[0].lines == [VIDEO]]
    marked = [col for col, cell in zip(test_view.columns, video_row) if cell.best]
    assert marked == ["Intelligent"] and video_row[test_view.columns.index("A2C-SA")].lines == [MISSING]
    (train_row,) = [row for row in train_view.rows if row[0].lines == [VIDEO]]
    assert [col for col, cell in zip(train_view.columns, train_row) if cell.best] == ["Intelligent"]
    write_html_report(grid, ResultStore(tmp_path / "store"), tmp_path / "reports")
    html = (tmp_path / "reports" / "index.html").read_text()
    assert 'id="driving_test-table"' in html and 'id="driving_train-table"' in html
    assert "on the driving score</span>" in html
    # the best learner by test reward: every learner scores the same, so the first, PG-MA (its median seed, 2)
    assert "Test episode: left the road at frame 257 of 627" in html
    assert "Test episode: drove to the end (frame 626 of 627); route completion 1.00, driving score 0.80" in html
    assert "Intelligent (intelligent agent): route completion 1.00 ± 0.00, driving score 0.80 ± 0.00 over 5 seed(s)" in html


def test_the_readme_block_links_the_driving_tables_and_quotes_the_driving_verdicts(grid):
    """The README's block links the driving tables (it quotes Table 1 and the claims, to stay short);
    driving_lines, the same table compact, gives route completion / driving score cell by cell."""
    row = next(line for line in driving_lines(grid, "reports") if line.startswith(f"| {VIDEO} |") and " / " in line)
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    assert cells[:5] == ["0.40 / 0.18", "0.50 / 0.40", "0.30 / —", "—", "1.00 / 0.80"]
    block = results_block(grid, "reports")
    assert "](reports/driving_test.md)" in block and "](reports/driving_train.md)" in block
    # PG-MA's reward equals PG-SA's, but it drives better in training
    assert ("- Multi-agent learns faster and better than single-agent, for PG and for A2C: **inconclusive** on the "
            "reward, **reproduced** on the driving score") in block
    assert "- The learners drive the test video as far as the intelligent agent: **not reproduced** on the test " \
           "route completion" in block


def test_bench_md_lists_the_driving_tables(grid, tmp_path):
    text = write_summary(grid, ResultStore(tmp_path / "store"), tmp_path).read_text()
    assert "[driving_test.md](driving_test.md) (.csv, .tex)" in text and "[driving_train.md](driving_train.md)" in text
