"""The fleet's health panel and a robot's figures in headless Chromium, on a run started by
``zenswarm launch S --console``: the panel lists every process; a stopped simworld is marked
stalled on the page (and the robots hold still, so a click lands on one); a click on a robot shows
its own figures and edits nothing. The time from SIGSTOP to the page's mark is printed. Set
``ZENSWARM_FLEET_SCREENSHOT=FILE.png`` to save the page as it shows both.
"""

from __future__ import annotations

import os
import signal
import time

import pytest
from launched_console import launched_console
from runtime_helpers import wait_until
from test_console_browser import _browser

N = 5


def _panel(browser) -> list[dict]:
    return browser.execute_script(
        "return [...document.querySelectorAll('#fleet .proc')].map((e) => ({...e.dataset}))")


@pytest.mark.processes
def test_the_fleet_panel_marks_a_stalled_process_and_a_click_shows_a_robot(tmp_path):
    browser = _browser()
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    try:
        with launched_console(tmp_path, count=N, swarm="fleetweb", extra=("--agents-per-process", "1")) as (
                c, launch, lines, path, opts):
            browser.get(c.url)
            assert wait_until(lambda: browser.execute_script("return window.zenswarmConsole.ready()"), 30), \
                browser.get_log("browser")
            assert wait_until(lambda: len(_panel(browser)) == N + 4 and all(p["state"] == "ok" for p in _panel(browser)),
                              60), _panel(browser)
            roles = sorted(p["role"] for p in _panel(browser))
            assert roles == sorted(["launcher", "hub", "sim", "console", *["agent"] * N])
            assert sorted(p["ids"] for p in _panel(browser) if p["role"] == "agent") == [str(i) for i in range(N)]
            text = browser.find_element(By.ID, "fleet").text
            assert "agent-3" in text and "Hz" in text and "link up" in text, text

            sim = next(p for p in c.state()["processes"] if p["role"] == "sim")
            assert wait_until(lambda: c.state()["t"] > 3.0, 30)
            os.kill(sim["pid"], signal.SIGSTOP)
            t0 = time.monotonic()
            try:
                assert wait_until(lambda: any(p["pid"] == str(sim["pid"]) and p["state"] == "stalled"
                                              for p in _panel(browser)), 30, interval=0.02), _panel(browser)
                marked = time.monotonic() - t0
                assert "1 not ok" in browser.find_element(By.ID, "fleet-sum").text

                # the world holds still: a click on robot 3 lands on it
                robot = next(r for r in c.state()["robots"] if r["id"] == 3)
                x, y = browser.execute_script("return window.zenswarmConsole.pagePoint(arguments[0], arguments[1])",
                                              robot["x"], robot["y"])
                canvas = browser.find_element(By.ID, "map")
                rect = canvas.rect
                ActionChains(browser).move_to_element_with_offset(
                    canvas, int(x - rect["x"] - rect["width"] / 2), int(y - rect["y"] - rect["height"] / 2)
                ).click().perform()
                assert wait_until(lambda: browser.execute_script("return window.zenswarmFleet.chosen()") == 3, 10)
                card = browser.find_element(By.ID, "robot-card")
                assert wait_until(lambda: card.is_displayed() and "cell mass" in card.text, 10), card.text
                figures = c.call("GET", "/api/robot?id=3")[1]
                fact = browser.execute_script(   # in one read: the card is redrawn every second
                    "return Object.fromEntries([...document.querySelectorAll('#robot dd')].map((e) => "
                    "[e.dataset.fact, e.textContent]))")
                assert fact["neighbours"] == (", ".join(map(str, figures["neighbours"])) or "none"), (fact, figures)
                assert fact["cell mass"] == f"{figures['cell_mass']:.4f}" and fact["control rate"].endswith(" Hz")
                assert c.state()["density_version"] == 0 and browser.find_element(By.ID, "edits").text == ""
                if os.environ.get("ZENSWARM_FLEET_SCREENSHOT"):     # docs/console.md's health panel
                    browser.save_screenshot(os.environ["ZENSWARM_FLEET_SCREENSHOT"])
            finally:
                os.kill(sim["pid"], signal.SIGCONT)
            assert wait_until(lambda: all(p["state"] == "ok" for p in _panel(browser)), 30), _panel(browser)
            print(f"\nthe page marked the stopped simworld stalled {marked * 1000:.0f} ms after SIGSTOP "
                  f"(page polls every 250 ms; {N} agents; load {os.getloadavg()[0]:.1f})")
    finally:
        browser.quit()
