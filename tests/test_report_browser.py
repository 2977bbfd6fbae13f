"""reports/index.html and reports/perception.html in a real headless Chromium: no failed request, no console
error, every image decoded, every video playable and advancing, the tables sorting on a header click.

Needs Debian's ``chromium`` and ``chromium-driver`` (.ci/run installs them) and selenium (the test extra);
skipped with the reason where they are absent, failed instead under CI or VIDEODRIVE_REQUIRE_SHARED=1.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from helpers.browser import (chromium, console_errors, failed_requests, full_page_screenshot, image_problems,
                             require_chromium, video_states)
from helpers.report_store import make_report_store

from videodrive.bench.reports import write_reports

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory, session_cache: Path) -> Path:
    """A report of the hand-made store, with the repository's perception report beside it (its contact sheets)."""
    out = tmp_path_factory.mktemp("browser-reports")
    if (REPO / "reports" / "perception.md").is_file():
        shutil.copy(REPO / "reports" / "perception.md", out / "perception.md")
        shutil.copytree(REPO / "reports" / "perception", out / "perception")
    write_reports(make_report_store(out.parent / f"{out.name}-results", session_cache), out)
    return out


@pytest.fixture(scope="module")
def browser(reports: Path):
    exe, driver = require_chromium()
    with chromium(exe, driver) as session:
        yield session


def column(session, table: str, col: int) -> list[str]:
    return session.execute_script(
        "return Array.from(document.querySelectorAll(arguments[0] + ' tbody tr'))"
        ".map(r => r.cells[arguments[1]].getAttribute('data-sort') ?? '')", f"#{table}", col)


def test_index_loads_cleanly_and_its_videos_play(browser, reports: Path, tmp_path: Path) -> None:
    browser.get((reports / "index.html").as_uri())
    assert browser.execute_script("return document.readyState") == "complete"
    assert failed_requests(browser) == []
    assert image_problems(browser) == []
    assert len(browser.find_elements("css selector", "img")) >= 5  # four curve panels and Figure 5
    videos = video_states(browser)
    assert len(videos) == 4  # the best learner's and the intelligent agent's test episodes, then the learner's in both views
    for v in videos:
        assert v["playable"] in ("probably", "maybe") and v["error"] is None, v
        assert v["played"] > 0, f"{v['src']} did not advance when played: {v}"
    assert console_errors(browser) == []
    shot = full_page_screenshot(browser, tmp_path / "index.png")
    assert shot.stat().st_size > 10_000


def test_tables_sort_on_a_header_click(browser, reports: Path) -> None:
    browser.get((reports / "index.html").as_uri())
    headers = browser.find_elements("css selector", "#table2-table thead th")
    names = [h.text for h in headers]
    col = names.index("Intelligent")
    before = column(browser, "table2-table", col)
    headers[col].click()
    after = column(browser, "table2-table", col)
    numbers = [float(v) for v in after if v]
    assert sorted(before) == sorted(after) and numbers == sorted(numbers, reverse=True)
    assert after[len(numbers):] == [""] * (len(after) - len(numbers))  # missing cells last
    assert headers[col].get_attribute("aria-sort") == "descending"
    headers[col].click()
    numbers = [float(v) for v in column(browser, "table2-table", col) if v]
    assert numbers == sorted(numbers) and headers[col].get_attribute("aria-sort") == "ascending"
    assert console_errors(browser) == []


def test_perception_page_loads_cleanly(browser, reports: Path, tmp_path: Path) -> None:
    browser.get((reports / "perception.html").as_uri())
    assert failed_requests(browser) == [] and image_problems(browser) == [] and console_errors(browser) == []
    if (reports / "perception.md").is_file():
        assert len(browser.find_elements("css selector", "#sheets img")) >= 1
    full_page_screenshot(browser, tmp_path / "perception.png")
