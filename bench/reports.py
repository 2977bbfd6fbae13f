"""Every report of a result store in one call: the tables, the driving tables, Figure 5, the claims, ``bench.md``,
the comparison with the paper and the page (``index.html``), in that order, from one
:class:`~videodrive.bench.tables.Grid`."""

from __future__ import annotations

import os
from pathlib import Path

from videodrive.bench import paper
from videodrive.bench.claims import write_claims
from videodrive.bench.closed_loop_tables import applies as closed_loop_applies
from videodrive.bench.closed_loop_tables import closed_loop_table
from videodrive.bench.driving_tables import write_driving_tables
from videodrive.bench.html_report import write_html_report
from videodrive.bench.provenance import store_notes
from videodrive.bench.slices import slice_lines
from videodrive.bench.store import ResultStore
from videodrive.bench.tables import Grid, figure5, generalisation_envs, load_grid, table1, table2, table3
from videodrive.envs.errors import VideoDriveError


def write_reports(store: ResultStore, out: str | os.PathLike[str], window: int | None = None,
                  preset: str | None = None) -> list[Path]:
    """Every report file from ``store`` (the learners of ``preset``, see :func:`load_grid`) into ``out``."""
    return write_grid_reports(load_grid(store, window, preset), store, out)


def write_grid_reports(grid: Grid, store: ResultStore, out: str | os.PathLike[str]) -> list[Path]:
    """Every report file of ``grid`` (loaded from ``store`` by :func:`load_grid`) into ``out``."""
    out = Path(out)
    if not grid.runs:
        raise VideoDriveError(f"no runs in the result store {store.root}; run `videodrive bench` first")
    paths = table1(grid, out) + table2(grid, out) + (table3(grid, out) if generalisation_envs(grid) else [])
    paths += write_driving_tables(grid, out)
    paths += closed_loop_table(grid, out) if closed_loop_applies(grid) else []
    paths += [figure5(grid, out), write_claims(grid, out)]
    paths.append(write_summary(grid, store, out))
    paths += [paper.write_paper(grid, out / paper.PAPER_MD)] if paper.applies(grid) else []
    paths += write_html_report(grid, store, out)
    return paths


def write_summary(grid: Grid, store: ResultStore, out: Path) -> Path:
    """``bench.md``: what the tables come from — profile, preset, seeds, run time, revisions — and links to them."""
    f = grid.facts()
    profiles = {r.config.get("profile", {}).get("name"): r.config.get("profile", {}) for r in grid.runs}
    lines = ["# videodrive bench", "",
             f"Result store `{store.root}`: {f['runs']} runs ({f['finished']} finished, {f['failed']} failed); "
             f"profile {', '.join(f['profiles'])}, preset {', '.join(f['presets']) or '—'}, seeds {f['seeds']}; "
             f"Table 1 averages the last {f['window']} training episodes.", "",
             f"Run time: {f['wall_s'] / 3600:.2f} h summed over the runs (each run's own wall time, with the "
             f"attempts a --resume continued; with several workers the grid took less). Code revision(s): {', '.join(f['revisions'])}.", ""]
    lines += slice_lines(grid.slices)
    lines += _provenance_lines(grid)
    for name, prof in sorted(profiles.items(), key=lambda kv: str(kv[0])):
        lines += [f"Profile *{name}*: envs {prof.get('envs')}, agents {prof.get('agents')}, {prof.get('episodes')} "
                  f"episodes, {prof.get('seeds')} seeds (`bench/profiles/{name}.toml` for a built-in one).", ""]
    lines += ["| file | what |", "|---|---|",
              "| [table1.md](table1.md) (.csv, .tex) | Table 1: training reward over the last episodes |",
              "| [table2.md](table2.md) (.csv, .tex) | Table 2: test reward over the whole video |",
              *(["| [table3.md](table3.md) (.csv, .tex) | Table 3: test reward per 100 frames on an unseen clip |"]
                if generalisation_envs(grid) else []),
              "| [driving_test.md](driving_test.md) (.csv, .tex) | the test episode driven: route completion, driving "
              "score, advance per step, infractions per 1,000 frames (metres) |",
              "| [driving_train.md](driving_train.md) (.csv, .tex) | the training episodes driven: driving score and "
              "route completion over the last episodes |",
              *(["| [closed_loop.md](closed_loop.md) (.csv, .tex) | the open-loop gap: policies trained on a "
                 "recorded synthetic clip tested in the closed loop of its world, beside policies trained there |"]
                if closed_loop_applies(grid) else []),
              "| [figure5.png](figure5.png) | Figure 5: learning curves, MA vs SA |",
              "| [claims.md](claims.md) | the paper's §7 claims: reproduced, not reproduced or inconclusive, on the reward "
              "and on the driving score |", ""]
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _provenance_lines(grid: Grid) -> list[str]:
    """bench.md's paragraphs on whether the store is what this code makes: damaged and unsealed runs, and how the
    runs' recorded perception and versions differ from this code's (:func:`~videodrive.bench.provenance.store_notes`)."""
    lines = []
    corrupt = [r for r in grid.runs if r.corrupt]
    if corrupt:
        lines += ["**Runs whose files no longer match their seal** (counted as failed, in no cell; delete each one's "
                  "directory and rerun it with `videodrive bench --resume`):", ""]
        lines += [f"- {r.key}: {'; '.join(r.corrupt.values())}" for r in corrupt] + [""]
    unsealed = sum(r.status == "finished" and not r.sealed for r in grid.runs)
    if unsealed:
        lines += [f"{unsealed} finished run(s) carry no seal (finished before videodrive sealed its runs' files): "
                  "their files are read unchecked.", ""]
    notes = store_notes(r.config for r in grid.runs if r.config)
    if notes:
        lines += ["**Not what this code makes:** the runs' `config.json` records differ from this code's:", ""]
        lines += [f"- {note}" for note in notes] + [""]
    else:
        lines += ["The runs' recorded perception backends (versions and options), perception cache schema, videodrive "
                  "and package versions are this code's.", ""]
    return lines



__all__ = ["write_reports", "write_grid_reports", "write_summary"]
