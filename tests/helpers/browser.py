"""Opening a report page in headless Chromium (Debian's ``chromium`` + ``chromium-driver``) through Selenium,
and what a page must pass there: no failed request, no console error, every image decoded, every video
playing. Used by tests/test_report_browser.py."""

from __future__ import annotations

import base64
import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

#: Where Debian puts the browser and its WebDriver (`apt-get install chromium chromium-driver`).
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
DRIVER_NAMES = ("chromedriver",)


def find_chromium() -> tuple[str, str] | None:
    """(browser, driver) executables on PATH, or None."""
    browser = next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)
    driver = next((p for p in map(shutil.which, DRIVER_NAMES) if p), None)
    return (browser, driver) if browser and driver else None


def require_chromium() -> tuple[str, str]:
    """The browser and driver; skip when absent, fail when CI or VIDEODRIVE_REQUIRE_SHARED=1 says they must be there."""
    reason = None
    try:
        import selenium  # noqa: F401
    except ImportError:
        reason = "selenium is not installed (pip install -e '.[test]')"
    found = find_chromium()
    if reason is None and found is None:
        reason = ("headless Chromium not found: install Debian's chromium and chromium-driver "
                  "(`apt-get install chromium chromium-driver`, which .ci/run does)")
    if reason is None:
        return found
    if os.environ.get("VIDEODRIVE_REQUIRE_SHARED") == "1" or os.environ.get("CI"):
        pytest.fail(f"{reason}, and CI / VIDEODRIVE_REQUIRE_SHARED=1 says the browser check must run")
    pytest.skip(reason)


@contextmanager
def chromium(browser: str, driver: str, width: int = 1400, height: int = 1000) -> Iterator[Any]:
    """A headless Chromium under Selenium that logs the console and the network (for :func:`page_problems`)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--mute-audio",
                "--autoplay-policy=no-user-gesture-required", f"--window-size={width},{height}",
                "--allow-file-access-from-files"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    session = webdriver.Chrome(service=Service(executable_path=driver), options=options)
    try:
        session.set_page_load_timeout(60)
        session.set_script_timeout(60)
        yield session
    finally:
        session.quit()


def failed_requests(session: Any) -> list[str]:
    """Requests that failed (Network.loadingFailed, or an HTTP status ≥ 400) since the last call."""
    failed = []
    for entry in session.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        params = message.get("params", {})
        if message.get("method") == "Network.loadingFailed" and not params.get("canceled"):
            failed.append(f"{params.get('errorText')} ({params.get('type')}, request {params.get('requestId')})")
        if message.get("method") == "Network.responseReceived":
            response = params.get("response", {})
            if int(response.get("status") or 0) >= 400:
                failed.append(f"HTTP {response['status']} {response.get('url')}")
    return failed


def console_errors(session: Any) -> list[str]:
    return [e["message"] for e in session.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


#: Resolves to one line per image that is not decoded with a non-zero size.
IMAGES_JS = """
const done = arguments[arguments.length - 1];
Promise.all(Array.from(document.images).map(img => img.decode().then(
    () => img.naturalWidth > 0 && img.naturalHeight > 0 ? null : `${img.src}: zero size`,
    err => `${img.src}: ${err}`))).then(r => done(r.filter(x => x)));
"""

#: Resolves to {src, playable, played, error} per video, played muted for `arguments[0]` ms; `played`: the seconds
#: of it played (the sum of its played ranges, so a short looping clip counts too).
VIDEOS_JS = """
const ms = arguments[0], done = arguments[arguments.length - 1];
const played = v => Array.from({length: v.played.length}, (_, k) => v.played.end(k) - v.played.start(k))
    .reduce((a, b) => a + b, 0);
Promise.all(Array.from(document.querySelectorAll("video")).map(v => {
  const source = v.querySelector("source");
  const playable = source ? v.canPlayType(source.type) : "";
  v.muted = true;
  return v.play().then(() => new Promise(r => setTimeout(r, ms))).then(
      () => ({src: v.currentSrc, playable, played: played(v), error: v.error && v.error.code}),
      err => ({src: v.currentSrc, playable, played: played(v), error: String(err)}));
})).then(done);
"""


def image_problems(session: Any) -> list[str]:
    return session.execute_async_script(IMAGES_JS)


def video_states(session: Any, play_ms: int = 1200) -> list[dict[str, Any]]:
    return session.execute_async_script(VIDEOS_JS, play_ms)


def full_page_screenshot(session: Any, path: Path) -> Path:
    """The whole page (beyond the viewport) as a PNG."""
    shot = session.execute_cdp_cmd("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True})
    path.write_bytes(base64.b64decode(shot["data"]))
    return path
