"""The console's look back, replay, tablet and two operators in headless Chromium, on real runs.

Set ``ZENSWARM_CONSOLE_SHOTS=docs/img`` to refresh docs/console.md's screenshots (console_back.png,
console_replay.png, console_tablet.png, and console_fleet.png: the live page with the fleet card);
otherwise they go to the test's temporary folder.
Skipped, saying which is missing, without Chromium, chromedriver or selenium (as the other
browser tests).
"""

import json
import math
import os
import time
from pathlib import Path

import pytest
from console_helpers import another_console, console_process, running_console
from runtime_helpers import wait_until
from test_console_browser import _browser

TARGET = (0.8, 0.2)
SCRUB = """const s = document.getElementById("scrub");
s.value = arguments[0]; s.dispatchEvent(new Event("input"));"""   # what dragging the range does


def _shot(browser, tmp_path: Path, name: str) -> None:
    folder = Path(os.environ.get("ZENSWARM_CONSOLE_SHOTS") or tmp_path)
    assert browser.save_screenshot(str(folder / name))


def _js(browser, expr: str, *args):
    return browser.execute_script(f"return {expr}", *args)


def _ready(browser, url: str) -> None:
    browser.get(url)
    assert wait_until(lambda: _js(browser, "window.zenswarmConsole.ready()"), 30), browser.get_log("browser")


def _no_errors(browser, origin: str = "") -> None:
    """No error in the browser's console (from ``origin``'s page: an earlier page whose console has
    stopped leaves its reconnection attempts in the log)."""
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE" and origin in e["message"]]
    assert not errors, errors


def _tracks(summary: Path) -> dict:
    run = json.loads(summary.read_text())
    return {round(t, 6): xy for t, xy in zip(run["tracks"]["t"], run["tracks"]["xy"])}


def _where_the_run_had_them(shown: dict, tracks: dict) -> bool:
    row = tracks.get(round(shown["t"], 6))
    return row is not None and all(math.hypot(r["x"] - row[r["id"]][0], r["y"] - row[r["id"]][1]) < 2e-4
                                   for r in shown["robots"])


@pytest.mark.processes
def test_scrub_back_return_to_live_and_replay_the_run(tmp_path):
    browser = _browser()
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select
    try:
        with running_console(tmp_path, count=6, duration=40.0, swarm="scrub", sample_every_s=0.05) as (c, summary):
            _ready(browser, c.url)
            assert wait_until(lambda: c.state()["t"] > 3.0, 30)     # a past worth scrubbing back to
            code, r = c.density(op="add", name="hot", mean=list(TARGET), sigma=0.1, weight=20)
            assert r["accepted"], r
            t_edit = r["t"]
            assert wait_until(lambda: c.state()["t"] > t_edit + 5.0, 60)
            assert _js(browser, "window.zenswarmConsole.playback().mode") == "live"

            # back to a moment before the edit: that moment's robots and density, and no edits from the map
            browser.execute_script(SCRUB, t_edit - 1.5)
            shown = lambda: _js(browser, "window.zenswarmConsole.shown()")  # noqa: E731
            # (the slider's step is 0.1 s: the moment asked is within 0.05 s of t_edit - 1.5)
            assert wait_until(lambda: shown()["t"] <= t_edit - 1.4 and shown()["version"] == 0, 20), shown()
            back = shown()
            assert browser.find_element(By.ID, "mode").text == "looking back"
            assert "edits are off" in browser.find_element(By.ID, "hint").text
            assert "back)" in browser.find_element(By.ID, "scrubt").text
            browser.find_element(By.ID, "map").click()
            time.sleep(1.0)
            assert c.state()["density_latest_version"] == 1          # the click made no edit
            _shot(browser, tmp_path, "console_back.png")

            # play at 4x from there: the playhead catches up with the run and the page is live again
            Select(browser.find_element(By.ID, "speed")).select_by_value("4")
            browser.find_element(By.ID, "play").click()
            assert wait_until(lambda: _js(browser, "window.zenswarmConsole.playback().playing"), 5)
            assert wait_until(lambda: _js(browser, "window.zenswarmConsole.playback().mode") == "live", 30)
            assert wait_until(lambda: shown()["version"] == 1 and shown()["t"] > t_edit + 5.0, 20)
            assert "hidden" in browser.find_element(By.ID, "mode").get_attribute("class")
            browser.execute_script("document.getElementById('fleet-card').scrollIntoView()")   # console-a's card
            time.sleep(0.5)
            _shot(browser, tmp_path, "console_fleet.png")
            _no_errors(browser)
        tracks = _tracks(summary)
        assert _where_the_run_had_them(back, tracks), back

        # the same run from its summary: it opens at the start, playing
        with console_process("--replay", str(summary)) as rc:
            _ready(browser, rc.url)
            pb = lambda: _js(browser, "window.zenswarmConsole.playback()")  # noqa: E731
            assert pb()["replay"] and pb()["mode"] == "past"
            assert browser.find_element(By.ID, "mode").text == "replay"
            assert not browser.find_element(By.ID, "golive").is_enabled()
            assert wait_until(lambda: shown()["t"] > pb()["from"] + 1.0, 20), (shown()["t"], pb())
            browser.find_element(By.ID, "play").click()                              # pause
            assert wait_until(lambda: not pb()["playing"], 5)
            time.sleep(0.5)
            paused = shown()["t"]
            time.sleep(1.0)
            assert shown()["t"] == paused
            browser.execute_script(SCRUB, t_edit + 0.5)                               # scrub past the edit
            assert wait_until(lambda: shown()["version"] == 1 and abs(shown()["t"] - (t_edit + 0.5)) < 0.3, 20)
            log = browser.find_element(By.ID, "log").text
            assert "v1 add hot" in log and "(operator)" in log, log
            assert _where_the_run_had_them(shown(), tracks)
            code, refused = rc.density(op="add", name="x", mean=[0.5, 0.5], sigma=0.1, weight=1)
            assert code == 409 and "replay" in refused["error"]
            _shot(browser, tmp_path, "console_replay.png")
            # 8x to the end: the playhead stops there
            Select(browser.find_element(By.ID, "speed")).select_by_value("8")
            t_from = shown()["t"]
            browser.find_element(By.ID, "play").click()
            assert wait_until(lambda: not pb()["playing"] and pb()["t"] >= pb()["to"], 30), pb()
            assert shown()["t"] > t_from + 5.0
            _no_errors(browser, rc.base)
    finally:
        browser.quit()


def _touch(browser, kind: str, points) -> None:
    """One touch event as the tablet's screen sends it (CSS pixels of the viewport)."""
    browser.execute_cdp_cmd("Input.dispatchTouchEvent", {
        "type": kind, "touchPoints": [{"x": x, "y": y, "id": i} for i, (x, y) in enumerate(points)]})


def _gesture(browser, start, end, steps: int = 8) -> None:
    """Fingers down at ``start``, moved in steps to ``end``, lifted."""
    _touch(browser, "touchStart", start)
    for k in range(1, steps + 1):
        _touch(browser, "touchMove", [(a[0] + (b[0] - a[0]) * k / steps, a[1] + (b[1] - a[1]) * k / steps)
                                      for a, b in zip(start, end)])
        time.sleep(0.02)
    _touch(browser, "touchEnd", [])


def _overlaps(rects) -> list:
    return [(a["id"], b["id"]) for k, a in enumerate(rects) for b in rects[k + 1:]
            if a["x"] < b["x"] + b["w"] - 0.5 and b["x"] < a["x"] + a["w"] - 0.5
            and a["y"] < b["y"] + b["h"] - 0.5 and b["y"] < a["y"] + a["h"] - 0.5]


PANELS = """return [...document.querySelectorAll("header, #map, #hint, #timeline, aside .card")]
  .filter((e) => e.offsetParent !== null || e.tagName === "HEADER")
  .map((e) => { const r = e.getBoundingClientRect();
                return {id: e.id || e.tagName, x: r.x, y: r.y, w: r.width, h: r.height,
                        inside: r.right <= innerWidth + 0.5 && r.bottom <= innerHeight + 0.5 || e.closest("aside") !== null}; });"""


@pytest.mark.processes
def test_a_tablet_taps_drags_pinches_and_pans_and_sees_another_consoles_edits(tmp_path):
    browser = _browser()
    from selenium.webdriver.common.by import By
    browser.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                            {"width": 1024, "height": 768, "deviceScaleFactor": 1, "mobile": True})
    browser.execute_cdp_cmd("Emulation.setTouchEmulationEnabled", {"enabled": True, "maxTouchPoints": 5})
    page = lambda x, y: _js(browser, "window.zenswarmConsole.pagePoint(arguments[0], arguments[1])", x, y)  # noqa: E731
    edits = lambda: browser.find_element(By.ID, "edits").text  # noqa: E731
    try:
        with running_console(tmp_path, count=5, swarm="tablet", name="ann@tablet") as (c, _), \
                another_console(c, "bo@desk") as desk:
            _ready(browser, c.url)
            assert _js(browser, "[innerWidth, innerHeight]") == [1024, 768]
            assert _js(browser, "matchMedia('(pointer: coarse)').matches")
            rects = browser.execute_script(PANELS)
            assert {"HEADER", "map", "hint", "timeline", "density-card", "error-card"} <= {r["id"] for r in rects}
            assert not _overlaps(rects), _overlaps(rects)
            assert all(r["inside"] for r in rects), rects

            _gesture(browser, [page(*TARGET)], [page(*TARGET)], steps=1)              # tap: a Gaussian there
            assert wait_until(lambda: "add op1" in edits() and "accepted: v1" in edits(), 20), edits()
            op1 = lambda: next((g for g in c.state()["density"] if g["name"] == "op1"), None)  # noqa: E731
            assert wait_until(lambda: op1() is not None, 20) and math.dist(op1()["mean_now"], TARGET) < 0.03
            # the ring is dragged where this page draws it, once the page has it (its scene lags the server's)
            drawn = lambda: next((g for g in _js(browser, "window.zenswarmConsole.shown()")["density"]  # noqa: E731
                                  if g["name"] == "op1"), None)
            assert wait_until(lambda: drawn() is not None, 20)
            _gesture(browser, [page(*drawn()["mean_now"])], [page(0.4, 0.6)])         # drag the ring: a move
            assert wait_until(lambda: "move op1" in edits() and "accepted: v2" in edits(), 20), edits()
            t_move = c.state()["t"]
            assert wait_until(lambda: c.state()["t"] > t_move + 1.5, 30)
            assert math.dist(op1()["mean_now"], (0.4, 0.6)) < 0.03, op1()

            # pinch: fingers 100 px apart spread to 300 px about the map's centre: 3x, that point kept
            m = browser.find_element(By.ID, "map").rect
            cx, cy = m["x"] + m["width"] / 2, m["y"] + m["height"] / 2
            under = _js(browser, "window.zenswarmConsole.worldPoint(arguments[0], arguments[1])", cx, cy)
            _gesture(browser, [(cx - 50, cy), (cx + 50, cy)], [(cx - 150, cy), (cx + 150, cy)])
            z = _js(browser, "window.zenswarmConsole.zoom()")
            assert abs(z["k"] - 3.0) < 0.05, z
            assert math.dist(page(*under), (cx, cy)) < 1.0
            # two fingers dragged together: a pan by the same pixels, no zoom
            _gesture(browser, [(cx - 60, cy), (cx + 60, cy)], [(cx - 60 + 80, cy + 40), (cx + 60 + 80, cy + 40)])
            z2 = _js(browser, "window.zenswarmConsole.zoom()")
            assert abs(z2["k"] - z["k"]) < 1e-6 and abs(z2["tx"] - z["tx"] - 80) < 1 and abs(z2["ty"] - z["ty"] - 40) < 1, (z, z2)
            time.sleep(0.5)
            assert c.state()["density_latest_version"] == 2                        # gestures made no edits

            # another console's edit appears here live, marked with who made it; ours there, with ours
            code, r = desk.density(op="add", name="far", mean=[0.2, 0.8], sigma=0.08, weight=4)
            assert r["accepted"] and r["version"] == 3, r
            other = "#log li.other"
            assert wait_until(lambda: "bo@desk (operator)" in " ".join(e.text for e in browser.find_elements(By.CSS_SELECTOR, other)), 20)
            mine = " ".join(e.text for e in browser.find_elements(By.CSS_SELECTOR, "#log li.mine"))
            assert "v1 add op1" in mine and "v2 move op1" in mine and "ann@tablet (operator)" in mine, mine
            assert wait_until(lambda: {g["name"]: g["by"] for g in desk.state()["density"]}.get("op1") == "operator:ann@tablet", 20)
            browser.execute_script("document.getElementById('fitview').click()")
            time.sleep(1.0)
            _shot(browser, tmp_path, "console_tablet.png")
            _no_errors(browser)
    finally:
        browser.quit()
