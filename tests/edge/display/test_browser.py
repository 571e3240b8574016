"""The operator display end to end in a real headless browser: `gesturelink demo` runs the whole pipeline (router,
controller with the simulated cell, the edge runtime replaying a synthetic operator's TWO, GRAB, EXPAND, and the
display) and Debian's chromium, driven through chromium-driver by Selenium, reads the page as an operator would.

It checks that the page shows the recognised TWO and GRAB, the fetch task and the cobot's mode, then publishes a
CROSS on the station's gesture key (as the edge box would) and checks that the page shows the hold and its reason.
Screenshots go to $GESTURELINK_SCREENSHOTS (`make screenshots` sets docs/), else the test's own folder.

`make test` installs chromium and chromium-driver from Debian's packages when they are missing and it can; without
them, or without the display extra or the shipped model, this test skips and says which.
"""

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from edge import bus, vocabulary, wire
from tests.edge.netutil import free_port

REPO = Path(__file__).resolve().parents[3]
MODEL = REPO / "models" / "gesture.int8.onnx"
CHROMIUM, DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1280,1240"]
STARTUP_S = 60  # the demo's processes up and the page loaded
STORY_S = 40  # TWO is recognised ~2.5 s into the replay, GRAB ~6.2 s, and the fetch starts at once

pytestmark = [
    pytest.mark.skipif(not (CHROMIUM.exists() and DRIVER.exists()),
                       reason="no /usr/bin/chromium and /usr/bin/chromedriver (apt-get install chromium "
                              "chromium-driver; `make test` does it where it can)"),
    pytest.mark.skipif(not MODEL.is_file(), reason=f"no {MODEL} (make train writes it)"),
]


@pytest.fixture
def browser():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (the dev extra)")
    from selenium.webdriver.chrome.service import Service

    pytest.importorskip("uvicorn", reason="the display extra is not installed")
    profile = tempfile.mkdtemp(prefix="gesturelink-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in FLAGS + [f"--user-data-dir={profile}"]:
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(str(DRIVER)), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


class Demo:
    """`gesturelink demo` in its own process, its output read line by line as it comes."""

    def __init__(self, out: Path, port: int):
        self.lines: list[str] = []
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "edge.cli", "demo", "--out", str(out), "--model", str(MODEL),
             "--display", f"127.0.0.1:{port}"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def find(self, pattern: str, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if m := re.search(pattern, line):
                    return m
            assert self.proc.poll() is None, "the demo exited early:\n" + "\n".join(self.lines[-30:])
            time.sleep(0.05)
        raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s:\n" + "\n".join(self.lines[-30:]))

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # the demo's own clean shutdown: every child stopped
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _text(driver, css: str) -> str:
    found = driver.find_elements("css selector", css)
    return found[0].text if found else ""


def _wait_text(driver, css: str, pattern: str, timeout_s: float, demo: Demo) -> str:
    """Until the element's text matches `pattern` (polling the live page); every text seen is in the failure."""
    seen: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        text = _text(driver, css)
        if re.search(pattern, text, re.IGNORECASE):  # .text is as shown: the mode is styled in capitals
            return text
        if not seen or seen[-1] != text:
            seen.append(text)
        assert demo.proc.poll() is None, "the demo exited early:\n" + "\n".join(demo.lines[-30:])
        time.sleep(0.1)
    raise AssertionError(f"{css} never matched {pattern!r} in {timeout_s} s; it showed {seen[-8:]}")


def _cross(seq: int) -> bytes:
    now = time.time_ns() // 1000
    return wire.GestureEvent(seq=seq, cell="cell1", station="s1", label="CROSS",
                             category=vocabulary.category("CROSS").value, score=0.97, threshold=0.85, onset_frame=0,
                             onset_time_us=0, detection_frame=1, detection_time_us=20_000, published_time_us=now,
                             model_id="browser-test", model_sha256="0" * 64).to_bytes()


def test_the_page_shows_recognition_the_fetch_and_a_hold(browser, tmp_path):
    shots = Path(os.environ.get("GESTURELINK_SCREENSHOTS") or tmp_path)
    shots.mkdir(parents=True, exist_ok=True)
    port = free_port()
    demo = Demo(tmp_path / "demo", port)
    try:
        router = demo.find(r"router up on (tcp/\S+)", STARTUP_S).group(1)
        demo.find(rf"display up: http://127\.0\.0\.1:{port}/", STARTUP_S)
        browser.get(f"http://127.0.0.1:{port}/?station=s1")
        _wait_text(browser, "#link", "live", STARTUP_S, demo)
        assert "Gestures in this cell" in browser.page_source and len(browser.find_elements(
            "css selector", ".legend figure")) == 9

        # between TWO and GRAB (3.7 s of the replay) the station's line says what the selection waits for
        _wait_text(browser, "#grammar-s1", r"tool 2 selected, GRAB to fetch, \d s left", STORY_S, demo)
        recent = _wait_text(browser, "#recent-s1", r"TWO \d\.\d\d → GRAB \d\.\d\d", STORY_S, demo)
        assert _text(browser, "#gesture-s1 .label") in ("GRAB", "EXPAND"), recent
        _wait_text(browser, "#cobot-task", r"task: fetch tool 2 -> s1", 15, demo)
        _wait_text(browser, "#cobot-mode", r"arm1 moving", 15, demo)
        _wait_text(browser, "#grammar-s1", r"fetch tool 2 -> s1 under way: CROSS to hold", 15, demo)
        _wait_text(browser, "#command", r"last command: fetch tool 2 -> s1 \(gesture", 15, demo)
        assert _text(browser, "#sensor-s1") == "hand" and "alive" in _text(browser, "#alive-s1")
        time.sleep(0.5)  # let the hand and the arm move on a little for the picture (nothing is asserted on it)
        browser.save_screenshot(str(shots / "display-fetch.png"))

        # the operator crosses their hands: the edge box publishes CROSS; the controller holds the cobot
        with bus.open_session(bus.ZenohConfig(mode="client", connect=[router])) as session:
            session.put(wire.station_key("cell1", "s1", "gesture"), _cross(1000))
            _wait_text(browser, "#cobot-mode", r"arm1 holding", 15, demo)
            _wait_text(browser, "#holds", r"HELD: CROSS from s1", 15, demo)
            _wait_text(browser, "#grammar-s1", r"cobot held \(CROSS from s1\): OK to resume", 15, demo)
            _wait_text(browser, "#events", r"held hold \(CROSS from s1\)", 15, demo)
        browser.save_screenshot(str(shots / "display-hold.png"))
    finally:
        demo.stop()
