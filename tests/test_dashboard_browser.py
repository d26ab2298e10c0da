"""Dashboard end to end in headless Debian Chromium driven by Playwright (no browser download).

At 1400 x 900 and without a click, the default view shows the 3D canvas, the live torque of the
front wheelset (real, estimated, filtered), the speed error and the filter state (each element's
box is checked against the viewport; a screenshot goes to ``tests/artifacts/``). Three pages see
the same simulation advance; closing one leaves the simulation running and the others updating.
The traces shown after switching tabs and after the run ended cover the latest window (read from
the uPlot charts themselves through viser's ``window.__viserTestpoints``). After a run with
realistic devices, a click on the Devices tab shows its description and plots, and its drive
dropdown switches them. Uses the 2D backend of the Scenario 2 smoke file (faster than real time).

Skips only when chromium is missing outside CI; with ``CI`` set a missing chromium fails. The
tests run one after the other on one xdist worker (group ``browser``): two software-rendering
Chromiums at once on the 2-core machine starve each other.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from headless_chromium import WEBGL_ARGS, require_chromium
from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import sync_playwright

from rollerrig.dashboard.app import serve
from rollerrig.scenario import SCENARIO_DIR

CHROMIUM = require_chromium()


pytestmark = pytest.mark.xdist_group("browser")

SMOKE = SCENARIO_DIR / "scenario2_imbalance_filter_smoke.toml"
SMALL = {"width": 480, "height": 360}
"""Viewport of the extra pages (software WebGL costs by the pixel)."""
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
VIEWPORT = {"width": 1400, "height": 900}
WINDOW_S = 1.0
"""Trace window [s] of the tab-switch test."""
TIME_RE = re.compile(r"t = (\d+\.\d{3}) s")
CHARTS_JS = """() => Object.values(window.__viserTestpoints?.uplots ?? {}).map((v) => {
  const c = v.chart, x = c.data[0];
  return {title: c.root.querySelector('.u-title')?.textContent ?? '', min: c.scales.x.min,
          max: c.scales.x.max, last: x.length ? x[x.length - 1] : null, width: c.width};
})"""


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=WEBGL_ARGS)
        yield b
        b.close()


@pytest.fixture
def app():
    server, dash = serve(SMOKE, port=0, block=False, overrides=['backend="2d"', "duration=60"])
    yield server, dash
    dash.close()
    server.stop()


def open_page(browser, server, viewport=VIEWPORT):
    page = browser.new_page(viewport=viewport)
    page.goto(f"http://127.0.0.1:{server.get_port()}")
    page.get_by_role("button", name="Start").wait_for(timeout=120_000)
    return page


def shown_time(page) -> float:
    text = page.get_by_text(TIME_RE).first.inner_text(timeout=60_000)
    return float(TIME_RE.search(text).group(1))


def wait_until(predicate, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"condition not met within {timeout} s")


def in_viewport(locator, viewport=VIEWPORT) -> bool:
    """The element's whole box is inside the viewport (it shows without scrolling or a click).
    False while the element is being re-rendered (live text and plots are)."""
    try:
        box = locator.bounding_box(timeout=2_000)
    except PlaywrightError:
        return False
    return (
        box is not None
        and box["width"] > 0
        and box["height"] > 0
        and box["x"] >= 0
        and box["y"] >= 0
        and box["x"] + box["width"] <= viewport["width"] + 0.5
        and box["y"] + box["height"] <= viewport["height"] + 0.5
    )


def chart(page, title_start: str) -> dict:
    charts = [c for c in page.evaluate(CHARTS_JS) if c["title"].startswith(title_start)]
    assert len(charts) == 1, [c["title"] for c in page.evaluate(CHARTS_JS)]
    return charts[0]


def test_default_view_shows_rig_torque_speed_error_and_filter_state(app, browser) -> None:
    server, dash = app
    page = open_page(browser, server)
    page.get_by_role("button", name="Start").click()
    wait_until(lambda: shown_time(page) > 1.0)
    # the 3D canvas (not one of uPlot's): most of the width between the two panels
    canvas = page.locator("canvas:not(.uplot canvas)").first
    wait_until(lambda: in_viewport(canvas))
    assert canvas.bounding_box()["width"] > 400
    plots = {
        "torque": page.locator(".uplot", has_text="Torque wheelset 1 (front)"),
        "speed error": page.locator(".uplot", has_text="Speed error w_ws - w_hat"),
        "filter bank": page.locator(".uplot", has_text="Multi-state filter bank"),
    }
    for plot in plots.values():
        wait_until(lambda p=plot: in_viewport(p))
    for label in ("real C_s", "estimated C~", "filtered C_hat"):
        wait_until(lambda x=label: in_viewport(plots["torque"].locator(".u-label", has_text=x)))
    wait_until(lambda: in_viewport(page.get_by_text(re.compile(r"Filter ON.*band \d+/\d+.*rad/s")).first))
    # the live plots show the run's latest window
    wait_until(lambda: chart(page, "Torque wheelset 1")["max"] > 1.0)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard_default.png"))
    assert (ARTIFACTS / "dashboard_default.png").stat().st_size > 10_000
    # filter off from the Parameters tab: the filter state says so, still without a tab change
    # (the server side first: on a loaded CI machine the page's click and its answer can take a
    # while, and a failure then says which half did not happen)
    page.get_by_role("tab", name="Parameters").click()
    page.get_by_label("Filter on").uncheck()
    wait_until(lambda: dash.session.snapshot().live.get("filter") is False)
    wait_until(lambda: dash.glance.filter_state.state.enabled is False)
    page.get_by_text("Filter OFF").first.wait_for(timeout=120_000)
    page.close()


def test_three_pages_see_the_run_and_one_may_leave(app, browser) -> None:
    server, dash = app
    pages = [open_page(browser, server, SMALL) for _ in range(3)]
    dash.session.start()
    for page in pages:  # every page sees time advance
        t0 = shown_time(page)
        wait_until(lambda p=page, t=t0: shown_time(p) > t + 0.2)
    pages[1].close()  # one leaves mid-run
    sim_t = dash.session.snapshot().time
    wait_until(lambda: dash.session.snapshot().time > sim_t + 0.5)
    assert dash.session.snapshot().state == "running"
    for page in (pages[0], pages[2]):
        t0 = shown_time(page)
        wait_until(lambda p=page, t=t0: shown_time(p) > t + 0.2)
    # a page that connects now gets the current state
    late = open_page(browser, server, SMALL)
    wait_until(lambda: shown_time(late) > sim_t)
    for page in (pages[0], pages[2], late):
        page.close()


def test_traces_show_the_latest_window_after_tab_switches_and_the_end(browser) -> None:
    server, dash = serve(SMOKE, port=0, block=False, overrides=['backend="2d"', "duration=3"])
    try:
        page = open_page(browser, server)
        dash.window.value = WINDOW_S  # shorter than the run: an old window would show
        dash.session.set_pacing("fast")
        dash.session.start()
        page.get_by_role("tab", name="Traces").click()
        page.get_by_role("tab", name="Spectrum").click()
        page.get_by_role("tab", name="Run").click()
        wait_until(lambda: dash.session.snapshot().state == "finished")
        end = dash.session.snapshot().time
        page.get_by_role("tab", name="Traces").click()

        def current() -> bool:
            titles = ("Torque wheelset", "Speed error", "Wheel speeds", "Anti-skid")
            charts = [c for c in page.evaluate(CHARTS_JS) if c["title"].startswith(titles)]
            return len(charts) == 5 and all(
                c["last"] == pytest.approx(end, abs=2e-3)
                and c["max"] == pytest.approx(end, abs=2e-3)
                and c["min"] == pytest.approx(end - WINDOW_S, abs=0.05)
                and c["width"] > 0
                for c in charts
            )

        wait_until(current)
        page.get_by_role("tab", name="Run").click()
        page.get_by_role("tab", name="Traces").click()
        wait_until(current)
        page.close()
    finally:
        dash.close()
        server.stop()


def test_devices_tab_shows_the_drives_and_encoders_of_a_realistic_run(browser) -> None:
    """After a short run with realistic devices, a click on the Devices tab shows its description
    and its three plots (not drawn before the click) up to the run's end; the page's drive dropdown
    switches them to another drive."""
    overrides = ['backend="2d"', 'devices.kind="realistic"', "duration=2"]
    server, dash = serve(SMOKE, port=0, block=False, overrides=overrides)
    try:
        page = open_page(browser, server)
        dash.window.value = WINDOW_S
        dash.session.set_pacing("fast")
        dash.session.start()
        wait_until(lambda: dash.session.snapshot().state == "finished")
        end = dash.session.snapshot().time

        def shown(titles: tuple[str, ...]) -> bool:
            charts = [c for c in page.evaluate(CHARTS_JS) if c["title"].startswith(titles)]
            return len(charts) == len(titles) and all(
                c["last"] == pytest.approx(end, abs=2e-3) and c["width"] > 0 for c in charts
            )

        front = ("Drive torque, front roller drive", "Roller speed, wheelset 1", "Encoder error, wheelset 1")
        wait_until(lambda: chart(page, "Torque wheelset 1")["last"] == pytest.approx(end, abs=2e-3))
        assert not [c for c in page.evaluate(CHARTS_JS) if c["title"].startswith(front)]
        page.get_by_role("tab", name="Devices").click()
        page.get_by_text("Realistic devices").first.wait_for(timeout=60_000)
        wait_until(lambda: shown(front), timeout=60.0)
        page.get_by_label("Drive").click()
        page.get_by_role("option", name="rear bogie motor").click()
        wait_until(lambda: dash.devices.drive.value == "rear bogie motor", timeout=30.0)
        rear = ("Drive torque, rear bogie motor", "Roller speed, wheelset 2", "Encoder error, wheelset 2")
        wait_until(lambda: shown(rear), timeout=60.0)
        page.close()
    finally:
        dash.close()
        server.stop()


def test_a_braking_scenario_shows_its_braking_view(browser) -> None:
    """The braking smoke scenario (2D, 3 s): the at-a-glance panel's Braking folder shows the
    train and wheel speeds up to the run's end, the WSP line and the adhesion ahead."""
    braking = SMOKE.with_name("braking_adhesion_change_smoke.toml")
    overrides = ['backend="2d"', "duration=3", "metrics.window=[0.0, 3.0]"]
    server, dash = serve(braking, port=0, block=False, overrides=overrides)
    try:
        page = open_page(browser, server)
        dash.session.set_pacing("fast")
        dash.session.start()
        wait_until(lambda: dash.session.snapshot().state == "finished")
        end = dash.session.snapshot().time

        def speeds_at_end() -> bool:  # the folder's plot, once drawn, reaches the run's end
            charts = [c for c in page.evaluate(CHARTS_JS) if c["title"].startswith("Train and wheel speeds")]
            return len(charts) == 1 and charts[0]["last"] == pytest.approx(end, abs=2e-3)

        wait_until(speeds_at_end)
        page.get_by_text("WSP per wheelset: 1:").first.wait_for(timeout=60_000)
        assert chart(page, "Adhesion ahead of the leading wheelset")["width"] > 0
        page.close()
    finally:
        dash.close()
        server.stop()
