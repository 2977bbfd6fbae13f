"""`videodrive report --readme README.md` rewrites the README's Results block from the store (and nothing else of
the file), so the README's quoted Table 1 and claims are the tool's, not a hand copy."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest
from helpers.sealed_store import SEEDS, add_run, make_store

from videodrive.bench.cli import main
from videodrive.bench.readme import block_name, markers, mean_std, readme_ready
from videodrive.bench.claims import claims
from videodrive.bench.tables import load_grid
from videodrive.envs.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = markers("hand")  # the profile of helpers.sealed_store
README = f"# A project\n\nIntro, kept.\n\n## Results\n\n{BEGIN}\nstale numbers\n{END}\n\nAfter, kept.\n"


def report(store, reports: Path, readme: Path) -> int:
    return main(["report", "--results", str(store.root), "--reports", str(reports), "--readme", str(readme)])


def test_the_block_is_the_stores_table1_and_claims_and_the_rest_is_kept(tmp_path):
    store = make_store(tmp_path / "store")
    readme = tmp_path / "README.md"
    readme.write_text(README)
    assert report(store, tmp_path / "reports", readme) == 0
    text = readme.read_text()
    head, block, tail = re.split(re.escape(BEGIN) + "|" + re.escape(END), text)
    assert head == "# A project\n\nIntro, kept.\n\n## Results\n\n" and tail == "\n\nAfter, kept.\n"
    assert "stale numbers" not in block
    table1 = (tmp_path / "reports" / "table1.md").read_text()
    # every cell of the block is the full table's mean ± std, rounded to one decimal
    full = dict(re.findall(r"\| (\S+) \| (-?[\d.]+ ± [\d.]+)<br>", table1))
    for env, cell in re.findall(r"\| (\S+) \| (-?[\d.]+ ± [\d.]+) \|", block):
        mean, std = (float(x) for x in full[env].split(" ± "))
        assert cell == f"{mean:.1f} ± {std:.1f}"
    assert re.search(r"\| TorcsOval \| -?[\d.]+ ± [\d.]+ \| -?[\d.]+ ± [\d.]+ \|", block)
    for verdict in claims(load_grid(store)):
        assert f"- {verdict.claim}: **{verdict.verdict}**" in block
    assert f"seeds {list(SEEDS)}" in block and "](reports/table1.md)" in block
    # the same store again: the file is not touched
    before = readme.stat().st_mtime_ns
    assert report(store, tmp_path / "reports", readme) == 0
    assert readme.read_text() == text and readme.stat().st_mtime_ns == before


def test_a_changed_store_changes_the_block(tmp_path):
    store = make_store(tmp_path / "store")
    readme = tmp_path / "README.md"
    readme.write_text(README)
    report(store, tmp_path / "reports", readme)
    first = readme.read_text()
    add_run(store, "TorcsOval-v0", "pg-ma", 0, values=[100.0] * 8)  # overwrite one seed with a high curve
    report(store, tmp_path / "reports", readme)
    assert readme.read_text() != first


@pytest.mark.parametrize("text", ["# no markers\n", f"{END}\n{BEGIN}\n", f"{BEGIN}\n{BEGIN}\n{END}\n"])
def test_a_readme_without_its_markers_is_one_clear_error_before_any_report(tmp_path, capsys, text):
    store = make_store(tmp_path / "store")
    readme = tmp_path / "README.md"
    readme.write_text(text)
    assert report(store, tmp_path / "reports", readme) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and f"--readme {readme}: it must hold the lines" in err
    assert readme.read_text() == text and not (tmp_path / "reports").exists()


def test_a_missing_readme_is_one_clear_error(tmp_path, capsys):
    assert report(make_store(tmp_path / "store"), tmp_path / "reports", tmp_path / "nope.md") == 2
    assert "nope.md: no such file" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="no such file"):
        readme_ready(tmp_path / "nope.md", "hand")


def test_the_repository_readme_has_its_blocks_and_make_report_writes_them():
    makefile = (REPO / "Makefile").read_text()
    for readme, profiles in (("README.md", ("default", "paper-fast", "driving")),
                             ("results/generalise/README.md", ("generalise",)),
                             ("results/closed-loop/README.md", ("closed-loop",)),
                             ("results/closed-loop-agent-view/README.md", ("closed-loop-agent-view",)),
                             ("results/driving-lane/README.md", ("driving-lane",))):
        text = (REPO / readme).read_text()
        for profile in profiles:
            begin, end = markers(profile)
            assert text.count(begin) == 1 and text.count(end) == 1, (readme, profile)
        assert f"--readme {readme}" in makefile, readme


def test_a_store_with_held_out_clips_quotes_table3(tmp_path):
    """The generalise store's block is Table 3 compact (mean ± std over seeds of the reward per 100 frames)."""
    from test_generalise import _held_out_store

    store = _held_out_store(tmp_path / "store", {"pg-ma": 8.0, "random": -0.02, "intelligent": 4.0})
    name = block_name(load_grid(store))
    begin, end = markers(name)
    readme = tmp_path / "README.md"
    readme.write_text(f"x\n{begin}\n{end}\n")
    assert report(store, tmp_path / "reports", readme) == 0
    block = readme.read_text().split(begin)[1].split(end)[0]
    table3 = {(r["clip"], r["agent"]): r for r in csv.DictReader(open(tmp_path / "reports" / "table3.csv"))}
    assert "| held-out clip | frames | PG-MA | Random | Intelligent |" in block and "Table 1" not in block
    for clip in ("night", "desert"):
        row = next(line for line in block.splitlines() if line.startswith(f"| {clip} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        for agent, cell in zip(("PG-MA", "Random", "Intelligent"), cells[2:]):
            mean, std = float(table3[clip, agent]["mean"]), float(table3[clip, agent]["std"])
            assert cell == f"{mean:.1f} ± {std:.1f}".replace("-0.0 ", "0.0 "), (clip, agent, cell)
    assert "-0.0" not in block


def test_a_cell_near_zero_is_never_minus_zero():
    assert mean_std([[-0.04, -0.02]], 2) == "0.0 ± 0.0"
    assert mean_std([[-0.06, -0.06]], 2) == "-0.1 ± 0.0" and mean_std([[1.0, 2.0]], 2) == "1.5 ± 0.7"
