"""`videodrive report --compare STORE_A STORE_B`: cells agreeing within their intervals, config differences, and
bitwise identical runs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from helpers.sealed_store import PROFILE, SEEDS, add_run, make_store, rewards

from videodrive.bench import cli
from videodrive.bench.compare import Comparison, Estimate, agreement, compare_stores, markdown
from videodrive.bench.harness import plan, run_grid
from videodrive.bench.profiles import load_profile
from videodrive.bench.provenance import package_versions
from videodrive.bench.store import ResultStore

ENV = "TorcsOval-v0"


def stores(tmp_path: Path) -> tuple[ResultStore, ResultStore]:
    """Store A (one env, two agents, three seeds) and B, a copy of it to edit."""
    a = make_store(tmp_path / "a", envs=(ENV,))
    shutil.copytree(a.root, tmp_path / "b")
    return a, ResultStore(tmp_path / "b")


def verdicts(c: Comparison) -> dict[tuple[str, str], str]:
    return {(x.table, x.agent): x.verdict for x in c.cells}


def test_agreement_needs_each_value_inside_the_other_interval():
    a = Estimate(1.0, 0.0, 2.0, 3)
    assert agreement(a, Estimate(1.5, 0.5, 2.5, 3), identical=False) == "agree"
    assert agreement(a, Estimate(1.9, 0.9, 2.5, 3), identical=False) == "agree"
    assert agreement(a, Estimate(1.9, 1.95, 2.5, 3), identical=False) == "differ"  # A's value outside B's interval
    assert agreement(a, Estimate(3.0, 0.5, 3.5, 3), identical=False) == "differ"  # B's value outside A's interval
    assert agreement(a, a, identical=True) == "identical"
    assert agreement(None, a, identical=False) == "only in B" and agreement(a, None, identical=False) == "only in A"
    one = Estimate(1.0, None, None, 1)
    assert agreement(one, Estimate(1.0, None, None, 1), identical=False) == "agree"
    assert agreement(one, Estimate(1.1, None, None, 1), identical=False) == "untestable"


def test_a_copy_of_a_store_is_identical_cell_by_cell_and_run_by_run(tmp_path, capsys):
    a, b = stores(tmp_path)
    c = compare_stores(a.root, b.root)
    assert c.agrees and set(verdicts(c).values()) == {"identical"} and len(c.cells) == 4
    assert len(c.pairs) == 6 and all(p.bitwise for p in c.pairs) and c.only == ([], [])
    assert all(p.config_differences() == ({}, {}) for p in c.pairs)
    text = markdown(c)
    assert "The stores agree." in text and "None: every paired run is bitwise identical." in text

    out = tmp_path / "cmp" / "compare.md"
    assert cli.main(["report", "--compare", str(a.root), str(b.root), "--output", str(out)]) == 0
    assert capsys.readouterr().out == out.read_text() == text


def test_a_run_that_drifts_agrees_and_says_where_it_parted(tmp_path):
    a, b = stores(tmp_path)
    drifted = rewards(ENV, "pg-ma", 1)
    drifted[5:] = [r + 1e-3 for r in drifted[5:]]  # float differences after 5 identical episodes
    add_run(b, ENV, "pg-ma", 1, drifted)
    c = compare_stores(a.root, b.root)
    v = verdicts(c)
    assert v[("Table 1", "pg-ma")] == "agree" and v[("Table 1", "random")] == "identical"
    assert v[("Table 2", "pg-ma")] == "identical"  # the test episode did not move
    (other,) = [p for p in c.pairs if not p.bitwise]
    assert other.a.key.seed == 1 and other.same_episodes == 5 and other.test_identical
    assert "| TorcsOval × PG-MA seed 1 | finished / finished | first 5 of 8 / 8 episodes identical, then" in markdown(c)


def test_a_shifted_cell_differs_and_the_command_exits_1(tmp_path, capsys):
    a, b = stores(tmp_path)
    for seed in SEEDS:
        add_run(b, ENV, "pg-ma", seed, [r + 50.0 for r in rewards(ENV, "pg-ma", seed)])
    c = compare_stores(a.root, b.root)
    v = verdicts(c)
    assert not c.agrees and v[("Table 1", "pg-ma")] == "differ" and v[("Table 2", "pg-ma")] == "differ"
    assert v[("Table 1", "random")] == "identical"
    assert cli.main(["report", "--compare", str(a.root), str(b.root)]) == 1
    assert "| TorcsOval | PG-MA |" in capsys.readouterr().out and "**differ**" in markdown(c)


def test_config_differences_are_listed_apart_from_the_expected_ones(tmp_path):
    a, b = stores(tmp_path)
    versions = {**package_versions(), "torch": "0.0-elsewhere"}
    for seed in SEEDS:
        add_run(b, ENV, "pg-ma", seed, config={"agent_config": {"lr": 1e-4}, "git": "fedcba9", "versions": versions})
    c = compare_stores(a.root, b.root)
    differing = {p.a.key: p.config_differences() for p in c.pairs}
    learner = [d for k, d in differing.items() if k.agent == "pg-ma"]
    assert all(d == ({"agent_config.lr": (1e-3, 1e-4)},
                     {"git": ("0123abc", "fedcba9"), "versions.torch": (package_versions()["torch"], "0.0-elsewhere")})
               for d in learner) and len(learner) == 3
    assert all(d == ({}, {}) for k, d in differing.items() if k.agent == "random")
    assert set(verdicts(c).values()) == {"identical"}  # the same rewards: a config difference alone moves no cell
    text = markdown(c)
    config, expected = text.split("### Fields expected to differ")
    assert "| `agent_config.lr` | `0.001` | `0.0001` | 3: " in config and "`git`" not in config.split("## Runs that differ")[1]
    assert "| `git` | `0123abc` | `fedcba9` | 3: " in expected and "`versions.torch`" in expected
    assert "3 differ in config" in text


@pytest.mark.parametrize("later, differs", [(False, False), (True, True)])
def test_a_field_added_later_is_no_difference_at_the_value_old_records_had(tmp_path, later, differs):
    """A record made before ``channels_last`` existed (no such field) pairs with one that has it off without a
    difference, and with one that has it on with the difference named."""
    a, b = stores(tmp_path)
    for seed in SEEDS:
        add_run(b, ENV, "pg-ma", seed, config={"agent_config": {"lr": 1e-3, "channels_last": later},
                                               "profile": {**PROFILE, "agent_options": {}}})
    learner = [p.config_differences()[0] for p in compare_stores(a.root, b.root).pairs if p.a.key.agent == "pg-ma"]
    assert len(learner) == 3
    assert all(d == ({"agent_config.channels_last": ("(absent)", True)} if differs else {}) for d in learner)


@pytest.mark.parametrize("stride, pool", [(1, True), (2, False)])
def test_network_fields_added_later_are_no_difference_at_their_old_values(tmp_path, stride, pool):
    """Records made before ``conv_stride`` and ``max_pool`` existed had stride 1 and max-pooling in effect: a
    record with those is no difference, one with the strided network (``lean``) differs in both fields."""
    a, b = stores(tmp_path)
    for seed in SEEDS:
        add_run(b, ENV, "pg-ma", seed, config={"agent_config": {"lr": 1e-3, "network": {"conv_stride": stride, "max_pool": pool}},
                                               "profile": PROFILE})
    learner = [p.config_differences()[0] for p in compare_stores(a.root, b.root).pairs if p.a.key.agent == "pg-ma"]
    expected = {} if stride == 1 else {"agent_config.network.conv_stride": ("(absent)", 2),
                                       "agent_config.network.max_pool": ("(absent)", False)}
    assert len(learner) == 3 and all(d == expected for d in learner)


def test_two_bench_runs_on_this_machine_are_bitwise_identical(tmp_path):
    """The same grid run twice here gives the same runs, bit for bit; the seeds only one store has are named."""
    roots = [tmp_path / "a", tmp_path / "b"]
    for root, seeds in zip(roots, (2, 3)):
        profile = load_profile("smoke").with_overrides(envs=["synthetic:straight-day"], agents=["pg-ma", "random"],
                                                       seeds=seeds, episodes=3)
        assert run_grid(plan(profile)[0], ResultStore(root), progress=False).failed == []
    c = compare_stores(*roots)
    assert len(c.pairs) == 4 and all(p.bitwise for p in c.pairs)
    assert sorted((r.key.agent, r.key.seed) for r in c.only[1]) == [("pg-ma", 2), ("random", 2)] and c.only[0] == []
    assert all(p.config_differences()[0] == {"profile.seeds": (2, 3)} for p in c.pairs)


@pytest.mark.parametrize("missing", ["a", "b"])
def test_comparing_with_no_store_is_one_clear_error(tmp_path, capsys, missing):
    a, b = stores(tmp_path)
    roots = {"a": str(a.root), "b": str(b.root), missing: str(tmp_path / "none")}
    assert cli.main(["report", "--compare", roots["a"], roots["b"]]) == 2
    assert f"no runs in the result store {tmp_path / 'none'}" in capsys.readouterr().err


@pytest.mark.parametrize("device, differs", [("cpu", False), ("cuda:0 (NVIDIA H100 80GB HBM3)", True)])
def test_the_device_recorded_later_is_no_difference_on_the_cpu(tmp_path, device, differs):
    """Runs recorded before ``device`` existed ran on the CPU: a record of ``cpu`` pairs with them, one made on a
    GPU differs, named."""
    a, b = stores(tmp_path)
    for seed in SEEDS:
        add_run(b, ENV, "pg-ma", seed, config={"agent_config": {"lr": 1e-3}, "device": device, "profile": PROFILE})
    learner = [p.config_differences()[0] for p in compare_stores(a.root, b.root).pairs if p.a.key.agent == "pg-ma"]
    assert len(learner) == 3
    assert all(d == ({"device": ("(absent)", device)} if differs else {}) for d in learner)
