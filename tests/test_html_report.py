"""reports/index.html and reports/perception.html from a result store: what the page holds, that it names
what is missing instead of breaking, that it regenerates byte-identically, and the replay it is built on."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from helpers.report_store import CLIP, GONE_CLIP, ODD_ENV, make_report_store

from videodrive.bench import replay
from videodrive.bench.html_report import MEDIA, Cell, mark_best, write_html_report
from videodrive.bench.store import ResultStore
from videodrive.bench.reports import write_reports
from videodrive.bench.tables import load_grid, write_table
from videodrive.bench.web_video import WebVideoWriter

REPO = Path(__file__).resolve().parents[1]
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class Page(HTMLParser):
    """The tags of a page, checked for nesting, with every src/href and the text of each table cell."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.refs: list[str] = []
        self.cells: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []
        self._cell: dict[str, str | None] | None = None
        self._cell_text: list[str] = []
        self.feed(text)
        self.close()
        if self.stack:
            self.errors.append(f"unclosed {self.stack}")

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.refs += [a[k] for k in ("src", "href") if a.get(k)]
        if tag == "td":
            self._cell, self._cell_text = a, []
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.cells.append(("".join(self._cell_text), self._cell))
            self._cell = None
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
            return
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell_text.append(data)


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory, session_cache: Path) -> ResultStore:
    return make_report_store(tmp_path_factory.mktemp("report-store") / "results", session_cache)


@pytest.fixture(scope="module")
def reports(store: ResultStore, tmp_path_factory: pytest.TempPathFactory, session_cache: Path) -> Path:
    out = tmp_path_factory.mktemp("reports")
    write_reports(store, out)
    return out


def test_page_is_valid_html_whose_every_reference_is_a_file_here(reports: Path) -> None:
    for name in ("index.html", "perception.html"):
        page = Page((reports / name).read_text())
        assert page.errors == [], name
        for ref in page.refs:
            if ref.startswith("#") or ref.startswith("data:"):
                continue
            assert "://" not in ref and not ref.startswith("/"), f"{name}: {ref} is not a relative reference"
            assert (reports / ref).is_file(), f"{name} references {ref}, which is not in the reports folder"


def test_page_holds_tables_curves_claims_replays_and_facts(reports: Path, store: ResultStore) -> None:
    html = (reports / "index.html").read_text()
    page = Page(html)
    text = " ".join(page.text)
    for heading in ("Table 1", "Table 2", "Learning curves", "Figure 5", "§7 claims", "Driving", "Run facts"):
        assert heading in text
    assert html.count("<details>") == 5  # one per claim, evidence folded
    assert len(re.findall(r'src="media/curves-[^"]+\.png"', html)) == 4  # a panel per env
    assert 'href="perception.html"' in html
    # Both test episodes of the synthetic clip replayed, as browser video, and each matching its stored rewards.
    # Then the learner's episode in both views: its replay above, and the same episode from a camera riding with it.
    videos = re.findall(r'<source src="(media/replay-[^"]+)" type="([^"]+)"', html)
    assert all(t.startswith(("video/mp4", "video/webm")) for _, t in videos)
    learner, intelligent, recorded_view, agent_view = (v for v, _ in videos)
    assert recorded_view == learner != intelligent and agent_view == learner.replace(".", "-agent-view.", 1)
    assert "as the recorded camera saw it" in text and "from a camera riding with the agent" in text
    assert text.count("Replayed rewards equal the stored ones") == 4
    # Missing things are said, not shown as broken players.
    assert f"The clip {GONE_CLIP}.mp4 is not on this machine" in text
    assert "This store has no stored actions: rerun with a newer videodrive." in text
    assert "RuntimeError: made to fail" in text  # the failed run, named
    assert "result store" in text and "0123abc" in text
    # No machine's folders on the page.
    assert str(store.root) not in html and str(reports) not in html and "/nowhere/" not in html


def test_best_cell_is_the_row_maximum_of_the_stored_test_rewards(reports: Path, store: ResultStore) -> None:
    means = {}
    for run in store.runs():
        if run.key.env == CLIP:
            means.setdefault(run.key.agent, []).append(run.test()["reward"])
    best = max(means, key=lambda a: np.mean(means[a]))
    html = (reports / "index.html").read_text()
    table2 = html[html.index('id="table2-table"'):]
    row = table2[table2.index(f"<td>{CLIP}</td>"):]
    row = row[: row.index("</tr>")]
    cells = re.findall(r"<td([^>]*)>([^<]*)", row)
    marked = [text for attrs, text in cells if 'class="best"' in attrs]
    assert marked == [f"{np.mean(means[best]):.2f} ± {np.std(means[best], ddof=1):.2f}"]


def test_mark_best_marks_ties_and_skips_missing() -> None:
    row = [Cell(["a"], 1.0), Cell(["—"]), Cell(["b"], 3.0), Cell(["c"], 3.0)]
    mark_best(row)
    assert [c.best for c in row] == [False, False, True, True]


def test_awkward_env_name_is_escaped_in_html_and_tex(reports: Path) -> None:
    html = (reports / "index.html").read_text()
    assert "odd&amp;#$_%{}~^\\env" in html and ODD_ENV not in html
    for name in ("table1.tex", "table2.tex"):
        tex = (reports / name).read_text().split("\n", 1)[1]  # after the comment line
        row = next(line for line in tex.splitlines() if line.startswith("odd"))
        assert row.startswith(r"odd\&\#\$\_\%\{\}\textasciitilde{}\textasciicircum{}\textbackslash{}env & ")


def test_tex_leaves_no_special_character_unescaped(tmp_path: Path) -> None:
    specials = "& # $ _ % { } ~ ^ \\ < >"
    write_table(tmp_path, "t", "title", "intro", ["env", "a&b"], [[specials, "1.00 ± 0.50<br>IQM —"]], [])
    body = (tmp_path / "t.tex").read_text().split("\n", 1)[1]
    cell = body.splitlines()[4].removesuffix(r" \\").split(" & ")[0]
    # Remove every escape this module writes; nothing special may be left.
    bare = re.sub(r"\\(textasciitilde|textasciicircum|textbackslash|textless|textgreater)\{\}|\\[&#$_%{}]", "", cell)
    assert re.sub(r"\s", "", bare) == "", cell
    assert r"1.00 $\pm$ 0.50 IQM --" in body


def test_report_regenerates_byte_identically_in_another_process(reports: Path, store: ResultStore, tmp_path: Path,
                                                                session_cache: Path) -> None:
    again = tmp_path / "again"
    env = {**os.environ, "VIDEODRIVE_CACHE_DIR": str(session_cache)}
    subprocess.run([sys.executable, "-m", "videodrive.bench.cli", "report", "--results", str(store.root), "--reports",
                    str(again)], check=True, env=env, cwd=tmp_path, capture_output=True)
    written = sorted(p.relative_to(reports) for p in reports.rglob("*") if p.is_file())
    assert written == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for rel in written:
        assert (reports / rel).read_bytes() == (again / rel).read_bytes(), f"{rel} differs between two reports"


def html_only(store: ResultStore, reports: Path, out: Path) -> None:
    """The HTML pages alone into ``out``, next to a copy of the tables of ``reports`` (no table recomputed)."""
    for table in ("table1.csv", "table2.csv", "figure5.png"):
        shutil.copy(reports / table, out / table)
    write_html_report(load_grid(store), store, out)


def test_stale_media_is_removed_and_other_files_kept(store: ResultStore, reports: Path, tmp_path: Path) -> None:
    media = tmp_path / MEDIA
    media.mkdir()
    (media / "replay-old-run.mp4").write_bytes(b"old")
    (media / "notes.txt").write_text("mine")
    html_only(store, reports, tmp_path)
    assert not (media / "replay-old-run.mp4").exists() and (media / "notes.txt").read_text() == "mine"
    html_only(store, reports, tmp_path)  # written again over itself: nothing the page shows is taken for stale
    refs = [r for r in Page((tmp_path / "index.html").read_text()).refs if r.startswith(MEDIA)]
    assert any(r.endswith("-agent-view.mp4") for r in refs) and all((tmp_path / r).is_file() for r in refs)


def test_perception_page_shows_the_markdown_and_its_contact_sheets(store: ResultStore, reports: Path,
                                                                  tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    (tmp_path / "perception").mkdir()
    plt.imsave(tmp_path / "perception" / "clip.png", np.zeros((4, 4, 3)))
    (tmp_path / "perception.md").write_text("# Perception\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n"
                                            "- [clip.mp4](perception/clip.png)\n- [gone](perception/gone.png)\n")
    html_only(store, reports, tmp_path)
    html = (tmp_path / "perception.html").read_text()
    assert '<img src="perception/clip.png"' in html and '<img src="perception/gone.png"' not in html
    assert "<td>1</td>" in html and Page(html).errors == []


def test_perception_page_without_perception_md_says_so(reports: Path) -> None:
    assert "has no perception.md" in (reports / "perception.html").read_text()


# ------------------------------------------------------------------- replay
def _run(store: ResultStore, agent: str):
    return next(r for r in store.runs() if r.key.env == CLIP and r.key.agent == agent)


def test_replay_reproduces_the_stored_rewards_and_frames(store: ResultStore, tmp_path: Path, session_cache: Path) -> None:
    import av

    run = _run(store, "intelligent")
    config, test = run.config(), run.test()
    rep = replay.replay_test_episode(config["env_spec"], config["env_config"], test, tmp_path / "v", session_cache,
                                     max_seconds=3)
    assert rep.matches and rep.steps == test["steps"] and rep.reward == pytest.approx(test["reward"], abs=1e-4)
    assert rep.shown == min(test["steps"], 29)
    with av.open(str(rep.path)) as video:
        frames = list(video.decode(video=0))
    assert len(frames) == rep.shown + 1 and (frames[0].width, frames[0].height) == (2 * config["env_config"]["w"],) * 2


def test_replay_reports_where_it_diverges(store: ResultStore, tmp_path: Path, session_cache: Path) -> None:
    run = _run(store, "intelligent")
    config, test = run.config(), run.test()
    test["step_rewards"][3] += 0.5
    rep = replay.replay_test_episode(config["env_spec"], config["env_config"], test, tmp_path / "v", session_cache,
                                     max_seconds=1)
    assert rep.diverged_at == 3 and "step 3: replayed reward" in rep.detail
    del test["step_actions"]
    with pytest.raises(replay.NoActions, match="no stored actions"):
        replay.replay_test_episode(config["env_spec"], config["env_config"], test, tmp_path / "w", session_cache)


def test_a_moved_store_finds_its_clip_and_model_in_the_data_folder(tmp_path: Path) -> None:
    data = tmp_path / "data"
    (data / "videos").mkdir(parents=True)
    (data / "models" / "yf").mkdir(parents=True)
    (data / "videos" / "night.mp4").write_bytes(b"")
    (data / "models" / "yf" / "m.onnx").write_bytes(b"")
    assert replay.clip_source("/elsewhere/data/videos/night.mp4", data) == str(data / "videos" / "night.mp4")
    assert replay.clip_source("/elsewhere/data/videos/day.mp4", data) is None
    assert replay.clip_source("synthetic:curved-day", None) == "synthetic:curved-day"
    moved = replay.relocate_config({"perception": {"objects": {"model": "/old/models/yf/m.onnx"}}, "w": 64}, data)
    assert moved == {"perception": {"objects": {"model": str(data / "models" / "yf" / "m.onnx")}}, "w": 64}


def test_web_video_gives_one_set_of_bytes_for_a_real_clip(shared_data: Path, tmp_path: Path) -> None:
    """Sixty frames of the real clip desert.mp4, encoded three times in one process with the heap stirred between,
    give one file. Before libx264 was held below AVX-512 on CPUs that have it, they gave a new file nearly every
    time on such a CPU (four encodes, four hashes, 2026-12-23), and so did the report's replays."""
    import cv2

    capture = cv2.VideoCapture(str(shared_data / "videos" / "desert.mp4"))
    frames = []
    while len(frames) < 60:
        ok, bgr = capture.read()
        assert ok, "desert.mp4 has at least 60 frames"
        frames.append(cv2.cvtColor(cv2.resize(bgr, (448, 448), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB))
    capture.release()
    stirred, written = [], set()
    for k in range(3):
        stirred.append(np.random.default_rng(k).bytes(1 << 20))
        with WebVideoWriter(tmp_path / f"desert-{k}", 10, (448, 448)) as out:
            for frame in frames:
                out.write(frame)
        written.add(out.path.read_bytes())
    assert len(written) == 1


def test_x264_is_held_below_avx512_only_where_the_cpu_has_it(tmp_path: Path) -> None:
    from videodrive.bench.web_video import X264_FLAGS_BELOW_AVX512, cpu_has_avx512, x264_params

    assert x264_params("threads=1", avx512=False) == "threads=1"
    assert x264_params("threads=1", avx512=True) == f"threads=1:asm={X264_FLAGS_BELOW_AVX512}"
    (tmp_path / "with").write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f avx512bw\n")
    (tmp_path / "without").write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512_vnni_x\n")
    assert cpu_has_avx512(tmp_path / "with") and not cpu_has_avx512(tmp_path / "without")
    assert not cpu_has_avx512(tmp_path / "absent")


def test_web_video_is_deterministic_and_decodes(tmp_path: Path) -> None:
    import av

    def write(stem: Path) -> Path:
        with WebVideoWriter(stem, 10, (64, 48)) as out:
            for k in range(12):
                frame = np.zeros((48, 64, 3), np.uint8)
                frame[:, 4 * k:4 * k + 4] = 255
                out.write(frame)
        return out.path

    a, b = write(tmp_path / "a"), write(tmp_path / "b")
    assert a.read_bytes() == b.read_bytes()
    with av.open(str(a)) as video:
        frames = [f.to_ndarray(format="rgb24") for f in video.decode(video=0)]
    assert len(frames) == 12 and frames[5][:, 21].mean() > 200 and frames[5][:, 40].mean() < 30
