"""The operator console in a real browser: Debian's chromium, driven by Playwright.

Playwright is pointed at the system's chromium (``make browser`` installs it);
it never downloads a browser. ``pytest --update-golden`` (or HRCPLAN_SCREENSHOT=1)
also rewrites docs/console.png, the manual's screenshot, from this test.
"""

from __future__ import annotations

import json
import os
import re
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect, sync_playwright

from tests.conftest import ROOT
from tests.test_serve import served

CHROMIUM = Path(os.environ.get("HRCPLAN_CHROMIUM", "/usr/bin/chromium"))
SCALE = 40.0  # time units a second: the robot's 50-unit moves take 1.25 s
SCREENSHOT = ROOT / "docs" / "console.png"


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not CHROMIUM.exists():
        pytest.fail(f"no chromium at {CHROMIUM}: run `make browser` (Debian's package), or set "
                    "HRCPLAN_CHROMIUM to a Chromium executable")
    with sync_playwright() as playwright:
        # --no-sandbox: Chromium's sandbox refuses to run as root, as CI does.
        launched = playwright.chromium.launch(executable_path=str(CHROMIUM),
                                              args=["--no-sandbox"])
        yield launched
        launched.close()


def _open(browser: Browser, url: str, width: int = 1280) -> Page:
    page = browser.new_page(viewport={"width": width, "height": 720})
    problems: list[str] = []
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.goto(url)
    page.problems = problems  # type: ignore[attr-defined]
    return page


def _send_now(page: Page) -> None:
    """The operator does not wait out the undo time: Send now."""
    page.locator("#send-now").click()
    expect(page.locator("#holds")).to_be_hidden()


CONTRAST = """() => [...document.querySelectorAll("g.bar")]
  .filter(g => g.querySelector("text").textContent).map(g => {
    const rgb = (el, p) => getComputedStyle(el)[p].match(/\\d+/g).slice(0, 3).map(Number);
    const lum = (c) => c.map(v => v / 255)
      .map(v => v <= 0.03928 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4))
      .reduce((s, v, i) => s + v * [0.2126, 0.7152, 0.0722][i], 0);
    const a = lum(rgb(g.querySelector("rect"), "fill"));
    const b = lum(rgb(g.querySelector("text"), "fill"));
    return [g.dataset.status, (Math.max(a, b) + 0.05) / (Math.min(a, b) + 0.05)];
  })"""
"""Each labelled bar's status and the contrast of its label against its fill (WCAG's)."""


def test_slider_and_failed_button_make_replans(browser: Browser, tmp_path: Path,
                                               request: pytest.FixtureRequest) -> None:
    with served("--time-scale", str(SCALE), "--out", tmp_path) as server:
        page = _open(browser, server.url)
        bars = page.locator("g.bar")
        expect(page.locator("#status")).to_have_text("not started: press Start")
        expect(page.locator("#stop")).to_be_disabled()
        page.wait_for_timeout(300)
        assert bars.count() == 0, "the run waits for the operator's Start"
        page.locator("#start").click()
        # The lanes: one per agent, the paper's optimal plan (4 robot, 3 human actions).
        expect(page.locator("g.lane")).to_have_count(2)
        expect(bars).to_have_count(7)
        expect(page.locator("#start")).to_be_disabled()
        assert page.locator("g.bar[data-agent=robot]").count() == 4
        assert page.locator("g.bar[data-agent=human]").count() == 3
        grasp = page.locator(".running-action", has_text="(grasp human blue wp4)")
        expect(grasp).to_be_visible()

        # The human can no longer reach wp5: the operator moves the slider, which sends
        # nothing until Apply, and then only after the undo time (or Send now).
        page.locator("input[data-agent=human][data-location=wp5]").fill("10")
        expect(page.locator("label.slider.edited")).to_have_count(1)
        page.locator("button.apply-state").click()
        expect(page.locator("#holds")).to_contain_text("state human: capacity at wp5 = 10")
        assert page.locator("#log li.state").count() == 0
        _send_now(page)
        expect(page.locator("#log li.state")).to_contain_text(["capacity at wp5 = 10"])
        # The controller waits for the running actions: the banner names them.
        banner = page.locator("#pending-banner")
        expect(banner).to_contain_text("Replan pending (state-change")
        expect(banner).to_contain_text("(grasp human blue wp4) (waits for your outcome")
        grasp.locator("button.succeeded").click()
        _send_now(page)
        # The controller waits for the robot's running move (50 units), then replans.
        replan = page.locator("g.replan[data-index='1']")
        expect(replan).to_have_attribute("data-reason", "state-change",
                                         timeout=(50 / SCALE + 1.0) * 1000)
        expect(banner).to_be_hidden()
        expect(page.locator("#replans")).to_contain_text("capacity at wp5 = 10")
        # The new allocation: the human puts the box down where it stands, the robot carries.
        place = page.locator(".running-action", has_text="(place human blue wp4)")
        expect(place).to_be_visible(timeout=1000)
        planned = page.locator("g.bar[data-plan='1']")
        assert planned.filter(has=page.locator("title", has_text="move robot wp4 wp5")).count()
        assert not page.locator("g.bar[data-plan='1'][data-agent=human]").filter(
            has=page.locator("title", has_text="wp5")).count()

        # A second tab sees the same run.
        other = _open(browser, server.url)
        expect(other.locator("g.replan")).to_have_count(1)
        expect(other.locator("input[data-agent=human][data-location=wp5]")).to_have_value("10")

        # The operator marks the human's place failed: the failure, then a replan.
        place.locator("button.failed").click()
        _send_now(page)
        expect(page.locator("g.bar.failed[data-agent=human]")).to_have_count(1)
        expect(page.locator("#log li.failed")).to_contain_text(["failed"])
        expect(page.locator("g.replan[data-index='2']")).to_have_attribute(
            "data-reason", "failure", timeout=(60 / SCALE + 1.0) * 1000)
        expect(other.locator("g.bar.failed[data-agent=human]")).to_have_count(1)
        again = page.locator(".running-action", has_text="(place human blue wp4)")
        expect(again).to_be_visible(timeout=1000)
        expect(page.locator("#metrics-table tr[data-row=failed] td").nth(2)).to_have_text("1")
        # Every label readable: at least 4.5:1 against its bar; failed and succeeded marked.
        contrasts = page.evaluate(CONTRAST)
        assert {status for status, _ in contrasts} >= {"succeeded", "failed", "planned"}
        assert all(ratio >= 4.5 for _, ratio in contrasts), contrasts
        expect(page.locator("g.bar.failed text")).to_contain_text(["✗"])
        expect(page.locator("g.bar.succeeded text").first).to_contain_text("✓")
        if request.config.getoption("--update-golden") or os.environ.get("HRCPLAN_SCREENSHOT"):
            page.wait_for_timeout(400)  # the now line a little past the replan
            page.screenshot(path=str(SCREENSHOT), full_page=True)

        # The rest of the run: the human's place succeeds; the robot carries the blue box to
        # wp5 while the human, away from wp5, takes the green one to wp2 (the cheaper plan).
        again.locator("button.succeeded").click()
        _send_now(page)
        for action in ("(move human wp4 wp3)", "(grasp human green wp3)", "(move human wp3 wp2)",
                       "(place human green wp2)"):
            running = page.locator(".running-action", has_text=action)
            expect(running).to_be_visible(timeout=(60 / SCALE + 2.0) * 1000)
            running.locator("button.succeeded").click()
            _send_now(page)
        expect(page.locator("#status")).to_have_text("ended: success",
                                                     timeout=(200 / SCALE + 2.0) * 1000)
        expect(page.locator("#log li.end")).to_contain_text(["SUCCESS"])
        for control in ("#stop", "#pause", "input[data-location=wp1]"):
            expect(page.locator(control)).to_be_disabled()
        with urllib.request.urlopen(server.url + "run.json", timeout=10) as response:
            run = json.loads(response.read())
        assert run["success"] is True
        assert [p["reason"] for p in run["plans"]][:3] == ["initial", "state-change", "failure"]
        placed = {(a["agent"], *a["args"][1:]) for a in run["actions"]
                  if a["name"] == "place" and a["outcome"] == "succeeded"}
        assert {("robot", "blue", "wp5"), ("human", "green", "wp2")} <= placed
        # More replans only if the click came after the robot's grasp of the box was due:
        # it then failed at its start (the box still in the human's hands), as it should.
        late = [a for a in run["actions"] if a["outcome"] == "failed" and a["agent"] == "robot"]
        assert run["replans"] == 2 + len(late)
        assert all("did not hold at its start" in a["why"] for a in late)
        for agent in ("robot", "human"):
            row = page.locator("#metrics-table tr[data-row=assigned] td").nth(
                1 + ["robot", "human"].index(agent))
            expect(row).to_have_text(str(run["assigned"][agent]))
        href = page.locator("#download").get_attribute("href")
        assert href == "/run.json"
        assert page.problems == [] and other.problems == []  # type: ignore[attr-defined]
    # Debriefing: the session again, read-only, with a scrubber.
    with served("--replay", scenario=tmp_path / "session-001") as replay:
        view = _open(browser, replay.url)
        expect(view.locator("#status")).to_have_text("replay, read-only · ended: success")
        expect(view.locator("g.replan")).to_have_count(run["replans"])
        for control in ("#start", "#stop", "#replan", "#note-text"):
            expect(view.locator(control)).to_be_disabled()
        expect(view.locator("#server-banner")).to_be_hidden()
        scrub = view.locator("#scrub")
        scrub.fill("3")  # the start, plan 0 and its first dispatch
        expect(view.locator("#scrub-at")).to_contain_text("message 3 of")
        expect(view.locator("g.replan")).to_have_count(0)
        expect(view.locator("g.bar[data-status=running]")).to_have_count(1)
        view.locator("#replay-on").click()
        expect(view.locator("g.bar[data-status=running]")).to_have_count(2)
        assert view.problems == []  # type: ignore[attr-defined]


def test_keys_undo_pause_a_narrow_page_and_a_server_that_stops(browser: Browser) -> None:
    with served("--time-scale", str(SCALE)) as server:
        page = _open(browser, server.url, width=800)
        # Below 1000 px, one column: the outcomes above the metrics, nothing cut.
        left, metrics = (page.locator(f"#{box}").bounding_box() for box in ("left", "metrics"))
        assert left and metrics and left["x"] == metrics["x"] and metrics["y"] > left["y"]
        assert page.evaluate("document.documentElement.scrollWidth") <= 800
        expect(page.locator("svg text.unit")).to_have_text("time (units)")
        page.locator("#start").click()
        # The operator has not reported the grasp by its planned end: it is late, not failed,
        # and the human's move waits for it, in words.
        grasp = page.locator(".running-action", has_text="(grasp human blue wp4)")
        expect(grasp.locator(".since")).to_contain_text("of 10 planned")
        expect(grasp).to_have_class(re.compile("overdue"), timeout=5000)
        expect(grasp.locator(".since")).to_contain_text("late by")
        expect(page.locator("g.bar.late[data-agent=human] title")).to_contain_text("late by")
        waiting = page.locator("#waiting li")
        expect(waiting).to_have_count(1)
        expect(waiting).to_contain_text("(move human wp4 wp5)")
        expect(waiting).to_contain_text("waits for (grasp human blue wp4) (late)")
        expect(page.locator("g.bar.waiting[data-agent=human] title")).to_contain_text(
            "waiting for (grasp human blue wp4)")
        # S reports the oldest running human action; U takes it back before it is sent.
        page.keyboard.press("s")
        expect(page.locator("#holds")).to_contain_text("(grasp human blue wp4) succeeded")
        page.keyboard.press("u")
        expect(page.locator("#holds")).to_be_hidden()
        expect(page.locator("#log li").last).to_contain_text("undone, not sent")
        # P pauses: the clock stands still, and every tab says so; P again runs it on.
        page.keyboard.press("p")
        expect(page.locator("#status")).to_have_text("paused")
        expect(page.locator("#pause")).to_have_text("Resume")
        page.wait_for_timeout(150)  # the clock's next tick
        stood = page.locator("#clock").text_content()
        page.wait_for_timeout(300)
        assert page.locator("#clock").text_content() == stood
        page.keyboard.press("p")
        expect(page.locator("#status")).to_have_text("live")
        assert not page.locator("g.bar.done").count()
        page.locator("input[data-agent=human][data-component=motivation]").fill("4")
        page.locator("button.apply-state").click()
        _send_now(page)
        expect(page.locator("#log li.state")).to_contain_text(["motivation = 4"])
        # The queued actions are cancelled; the running ones stay until they end.
        expect(page.locator("#log li.cancel")).to_have_count(1)
        before = page.locator("g.bar").count()
        assert before == 2
        page.reload()
        expect(page.locator("g.bar")).to_have_count(before)
        expect(page.locator("input[data-agent=human][data-component=motivation]")
               ).to_have_value("4")
        # A world change the domain cannot have is refused, saying why; it changes nothing.
        page.locator("#facts-add").fill("(at blue mars)")
        page.locator("#facts-send").click()
        expect(page.locator("#holds")).to_contain_text("facts: +(at blue mars)")
        _send_now(page)
        expect(page.locator("#log li.error").last).to_contain_text("'mars' is not an agent")
        # Replan now is held like the rest; a note goes at once, to the log and log.csv.
        page.keyboard.press("r")
        expect(page.locator("#holds")).to_contain_text("replan now")
        page.keyboard.press("u")
        expect(page.locator("#holds")).to_be_hidden()
        page.keyboard.press("n")
        page.keyboard.type("P07 asks where the box goes")
        page.keyboard.press("Enter")
        expect(page.locator("#log li.note")).to_contain_text(["P07 asks where the box goes"])
        with urllib.request.urlopen(server.url + "log.csv", timeout=10) as response:
            assert ",note,P07 asks where the box goes" in response.read().decode("utf-8")
        page.once("dialog", lambda dialog: dialog.accept())
        page.locator("#stop").click()
        expect(page.locator("#status")).to_have_text("ended: failure")
        expect(page.locator("#log li.end").last).to_contain_text("the operator stopped the run")
        # What ran when the run was stopped is drawn stopped, not failed.
        expect(page.locator("g.bar.stopped[data-agent=human]")).to_have_count(1)
        assert page.locator("g.bar.failed").count() == 0
        assert page.problems == []  # type: ignore[attr-defined]
    # The server is gone: the tab says so, and nothing can be pressed.
    expect(page.locator("#status")).to_have_text("ended: failure · server stopped")
    expect(page.locator("#server-banner")).to_be_visible()
    expect(page.locator("#start")).to_be_disabled()
    page.close()


def test_robots_without_a_bridge_are_the_operators(browser: Browser) -> None:
    with served("--robot", "bridge", "--time-scale", str(SCALE)) as server:
        page = _open(browser, server.url)
        expect(page.locator("#bridge")).to_have_text("robot bridge: none connected")
        page.locator("#start").click()
        # No bridge: the robot's move waits for one, says so, and the operator can play it.
        expect(page.locator("#bridge-banner")).to_contain_text("(move robot wp1 wp3)")
        move = page.locator(".running-action", has_text="(move robot wp1 wp3)")
        expect(move).to_contain_text("waiting for the robot bridge")
        move.locator("button.succeeded").click()
        _send_now(page)
        expect(page.locator("#log li")).to_contain_text(["done (move robot wp1 wp3): succeeded"])
        assert page.problems == []  # type: ignore[attr-defined]
        page.close()
