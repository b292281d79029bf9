"""The web console in a real browser: headless Chromium clicks on the map of a real run, and the
robots receive the new density version and move toward the click; the keyboard and a (stand-in)
gamepad drive a leader-follower run's leader, and the pad rumbles with the force.

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package (the test extra;
``.ci/run`` installs the browser); skipped, saying which is missing, where they are not.
Set ``ZENSWARM_CONSOLE_SCREENSHOT=docs/img/console.png`` to refresh the README's screenshot.
"""

import math
import os
import shutil
import tempfile
import time

import pytest
from console_helpers import running_console
from runtime_helpers import wait_until

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
# Chromium as root, with the network closed: no sandbox, no GPU, nothing that calls home
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1440,960"]
TARGET = (0.85, 0.15)


def _browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.skip("selenium is not installed (pip install -e '.[test]')")
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("Chromium or chromedriver not found (Debian: apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in [*FLAGS, f"--user-data-dir={tempfile.mkdtemp(prefix='zenswarm-chromium-')}"]:
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service(DRIVER))


def _gap(state) -> float:
    """Distance from the robots' mean position to the click target."""
    n = len(state["robots"])
    return math.dist((sum(r["x"] for r in state["robots"]) / n, sum(r["y"] for r in state["robots"]) / n), TARGET)


@pytest.mark.processes
def test_a_click_on_the_map_moves_the_swarm(tmp_path):
    browser = _browser()
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    try:
        with running_console(tmp_path, count=6, duration=180.0, swarm="browser") as (c, summary):
            browser.get(c.url)
            assert wait_until(lambda: browser.execute_script("return window.zenswarmConsole.ready()"), 30), \
                browser.get_log("browser")
            canvas = browser.find_element(By.ID, "map")
            browser.execute_script("document.getElementById('weight').value = '20';"
                                   "document.getElementById('sigma').value = '0.1';")
            assert wait_until(lambda: c.state()["t"] > 3.0, 30)  # past the first transient
            before = c.state()
            # where the page draws TARGET, as an offset from the canvas centre (Selenium 4's origin)
            x, y = browser.execute_script("return window.zenswarmConsole.pagePoint(arguments[0], arguments[1])", *TARGET)
            rect = canvas.rect
            ActionChains(browser).move_to_element_with_offset(
                canvas, int(x - rect["x"] - rect["width"] / 2), int(y - rect["y"] - rect["height"] / 2)).click().perform()

            # the page shows the holder's acceptance, with the sim time it is in force from
            assert wait_until(lambda: "accepted: v1, in force from t =" in browser.find_element(By.ID, "edits").text, 20), \
                browser.find_element(By.ID, "edits").text
            assert wait_until(lambda: c.state()["density_version"] == 1, 20)
            added = next(g for g in c.state()["density"] if g["name"] == "op1")
            assert math.dist(added["mean_now"], TARGET) < 0.02 and added["weight_now"] == 20.0
            t_edit = c.state()["t"]
            assert wait_until(lambda: c.state()["t"] > t_edit + 6.0, 60)
            after = c.state()
            print(f"gap to the click: {_gap(before):.3f} m at t = {before['t']:.1f} s, "
                  f"{_gap(after):.3f} m at t = {after['t']:.1f} s")
            assert _gap(after) < _gap(before) - 0.1, (before["robots"], after["robots"])
            time.sleep(1.0)  # one more scene, for the picture
            shot = os.environ.get("ZENSWARM_CONSOLE_SCREENSHOT") or str(tmp_path / "console.png")
            assert browser.save_screenshot(shot)
            # drag the ring to (0.6, 0.3): a move; then re-weight and delete the selected one
            edits = lambda: browser.find_element(By.ID, "edits").text  # noqa: E731
            mean = next(g for g in c.state()["density"] if g["name"] == "op1")["mean_now"]
            x0, y0 = browser.execute_script("return window.zenswarmConsole.pagePoint(arguments[0], arguments[1])", *mean)
            x1, y1 = browser.execute_script("return window.zenswarmConsole.pagePoint(0.6, 0.3)")
            ActionChains(browser).move_to_element_with_offset(
                canvas, int(x0 - rect["x"] - rect["width"] / 2), int(y0 - rect["y"] - rect["height"] / 2)) \
                .click_and_hold().move_by_offset(int(x1 - x0), int(y1 - y0)).release().perform()
            assert wait_until(lambda: "move op1" in edits() and "accepted: v2" in edits(), 20), edits()
            browser.find_element(By.ID, "selweight").clear()
            browser.find_element(By.ID, "selweight").send_keys("2.5")
            browser.find_element(By.ID, "reweight").click()
            assert wait_until(lambda: "weight op1 → 2.5" in edits() and "accepted: v3" in edits(), 20), edits()
            browser.find_element(By.ID, "delete").click()
            assert wait_until(lambda: "remove op1" in edits() and "accepted: v4" in edits(), 20), edits()
            assert wait_until(lambda: c.state()["density_version"] == 4, 20)
            assert "op1" not in [g["name"] for g in c.state()["density"]]
            assert wait_until(lambda: "none" in browser.find_element(By.ID, "selected").get_attribute("class"), 10)
            assert browser.find_element(By.ID, "selname").text == "no component selected"
            assert "refused" not in edits()
            assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
            browser.get(c.base + "/")                                # without the token: told so
            assert wait_until(lambda: "token" in browser.find_element(By.ID, "link").text, 10)
    finally:
        browser.quit()
    import json

    s = json.loads(summary.read_text())
    assert 1 in s["density_version"] and max(s["density_version"]) == 4   # the run itself switched versions


# A stand-in for a game controller (none is attached here): what navigator.getGamepads() returns
# for a pad whose left stick is held at AXES, with a vibration actuator that records each effect.
FAKE_PAD = """
window.rumbles = [];
const pad = {id: "test pad", axes: arguments[0], buttons: [],
             vibrationActuator: {playEffect: (type, p) => { window.rumbles.push([type, p.strongMagnitude]);
                                                            return Promise.resolve("complete"); }}};
navigator.getGamepads = () => [pad];
"""


@pytest.mark.processes
def test_the_keyboard_and_a_gamepad_drive_the_leader_and_the_pad_rumbles_with_the_force(tmp_path):
    browser = _browser()
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    try:
        with running_console(tmp_path, count=5, swarm="pad", kind="leader_follower") as (c, _):
            leader = lambda: next(r for r in c.state()["robots"] if r["id"] == 4)  # noqa: E731
            browser.get(c.url)
            assert wait_until(lambda: browser.execute_script("return window.zenswarmConsole.ready()"), 30)
            start = leader()
            ActionChains(browser).key_down(Keys.ARROW_RIGHT).perform()   # along the chain: the team follows
            time.sleep(2.5)
            ActionChains(browser).key_up(Keys.ARROW_RIGHT).perform()
            moved = leader()
            assert moved["x"] - start["x"] > 0.1, (start, moved)
            assert wait_until(lambda: "driven here" in browser.find_element(By.ID, "devstate").text, 10)

            browser.execute_script(FAKE_PAD, [0.0, -1.0])                 # stick up: across the chain
            time.sleep(2.5)
            rumbles = browser.execute_script("return window.rumbles")
            browser.execute_script(FAKE_PAD, [0.0, 0.0])
            pushed = leader()
            # sideways to the chain M~ is near 0: the force takes back nearly all of the push (the
            # keyboard's push along the chain moved the leader 0.1 m and more in the same time)
            assert abs(pushed["y"] - moved["y"]) < 0.05, (moved, pushed)
            assert rumbles and {kind for kind, _ in rumbles} == {"dual-rumble"}
            assert max(m for _, m in rumbles) > 0.5 and all(0 <= m <= 1 for _, m in rumbles), rumbles
            assert "gamepad: test pad (rumble)" in browser.find_element(By.ID, "padstate").text
            assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    finally:
        browser.quit()
