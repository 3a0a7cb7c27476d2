"""Playwright fixtures: Debian's Chromium, headless with software WebGL, against a real
dashboard on 127.0.0.1 (real trainer processes, tiny PPO config).

Software WebGL draws few frames per second, so these tests check state and content,
never frame rates (`ism-lab bench dashboard` measures those)."""

from __future__ import annotations

import shutil

import pytest

from tests.dashboard_helpers import dashboard_config, free_port, wait_for

from ism_lab.bench.headless_browser import CHROMIUM_ARGS, chromium_path

CHROMIUM = chromium_path()
VIEWPORT = {"width": 1600, "height": 1000}

# The page's frames, at most FRAMES_PER_S. A software-WebGL frame of the dashboard costs
# Chromium 0.1-0.25 CPU-s whatever the canvas size (measured: a quarter of the pixels drew
# no faster), and viser draws one for every scene update, so an open page took about a
# core and a half of the two a test machine has, away from the trainers it watches. The
# tests check state and content, never motion; a user's browser draws at its own rate.
# Every callback asked for before a frame runs in that one frame, as the browser does.
FRAMES_PER_S = 2
FRAME_CAP = """(() => {
  const frame = window.requestAnimationFrame.bind(window);
  const waiting = new Map();
  let nextHandle = 0, scheduled = false;
  window.requestAnimationFrame = (callback) => {
    waiting.set(++nextHandle, callback);
    if (!scheduled) {
      scheduled = true;
      setTimeout(() => frame((t) => {
        scheduled = false;
        const due = [...waiting.values()];
        waiting.clear();
        for (const c of due) c(t);
      }), %d);
    }
    return nextHandle;
  };
  window.cancelAnimationFrame = (handle) => { waiting.delete(handle); };
})();""" % (1000 // FRAMES_PER_S)

# And the page composited in software: compositing through SwiftShader's GL cost the GPU
# process about as much again as the WebGL frames themselves (0.25 against 0.14 of a core
# at 2 frames/s, measured with /proc).
TEST_ARGS = ["--disable-gpu-compositing"]


@pytest.fixture(scope="session")
def chromium():
    sync_api = pytest.importorskip("playwright.sync_api")
    if not shutil.which(CHROMIUM):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS + TEST_ARGS)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def dash(tmp_path_factory):
    from ism_lab.dashboard.server import Dashboard

    d = Dashboard(dashboard_config(tmp_path_factory.mktemp("browser")), host="127.0.0.1", port=free_port())
    d.start()
    yield d
    d.stop()


def open_dashboard(browser, dash, **context_args):
    """A fresh browser context (own camera, own downloads) with the dashboard loaded."""
    context = browser.new_context(**{"viewport": VIEWPORT, "accept_downloads": True, **context_args})
    context.add_init_script(FRAME_CAP)
    page = context.new_page()
    before = set(dash.server.get_clients())
    page.goto(dash.url)
    # generous: on a loaded 2-core machine a software-WebGL page can take a while
    page.get_by_text("Connecting...").wait_for(state="detached", timeout=120_000)
    page.get_by_text("ISM Lab").first.wait_for(timeout=60_000)
    new = wait_for(lambda: set(dash.server.get_clients()) - before, timeout=120, what="the browser to connect")
    page.client_id = min(new)  # the server's id for this browser (ids start at 0)
    return page


@pytest.fixture(scope="module")
def module_page(chromium, dash):
    p = open_dashboard(chromium, dash)
    yield p
    p.context.close()


def as_opened(page):
    """`page` back at its full size and on the first tab of each tab group, as it opened."""
    if page.viewport_size != VIEWPORT:
        page.set_viewport_size(VIEWPORT)
    for first in ("Train", "ISM"):
        tab(page, first)
    return page


@pytest.fixture
def page(module_page):
    """The module's one browser page, as it opened (`as_opened`). One page for all the
    module's tests, as a user keeps one open: an open page keeps software WebGL busy on
    about one core (viser redraws while a batched mesh is shown), and loading it again
    for every test cost 5-7 s of a loaded machine each time.
    test_page_loads_with_its_controls checks what a fresh page shows; a second, fresh
    page is test_several_browsers_each_with_its_own_camera's."""
    return as_opened(module_page)


def select(page, label: str, option: str) -> None:
    """Pick `option` in the dropdown labelled `label` (a Mantine select)."""
    page.get_by_role("combobox", name=label).click()
    page.get_by_role("option", name=option, exact=True).click()


def set_number(page, label: str, value) -> None:
    box = page.get_by_label(label, exact=True)
    box.fill(str(value))
    box.press("Enter")


def type_then(page, label: str, text: str, key: str) -> None:
    """Type `text` into the number field `label` key by key, as a user does, then press
    `key`: Enter, or Tab to leave the field."""
    box = page.get_by_label(label, exact=True)
    box.click()
    box.press("Control+a")
    box.press_sequentially(text, delay=80)
    box.press(key)


def fits(locator) -> bool:
    """Whether the element (a table) is no wider than the box it scrolls in: nothing cut
    off at the panel's edge."""
    return locator.evaluate("t => t.scrollWidth <= t.parentElement.clientWidth + 1")


def in_view(locator) -> bool:
    return locator.evaluate(
        "e => { const r = e.getBoundingClientRect(); "
        "return r.height > 0 && r.top >= 0 && r.bottom <= window.innerHeight; }"
    )


def text_input(page, label: str):
    """The text field labelled `label` (viser gives text inputs no id for their label,
    so get_by_label cannot find them: the input beside the label instead)."""
    return page.locator(f"xpath=//label[normalize-space()='{label}']/ancestor::*[.//input][1]//input")


def tab(page, name: str) -> None:
    """Show tab `name`. Only a tab not already shown is clicked: a click waits for the
    page to hold still over two frames, which software WebGL draws slowly."""
    button = page.get_by_role("tab", name=name)
    if button.get_attribute("aria-selected") != "true":
        button.click()


def scene_canvas(page):
    canvas = page.locator("canvas").first
    canvas.wait_for()
    return canvas


def close_notifications(page) -> None:
    """Close every notification shown, as a user does before clicking under one:
    viser stacks them over the scene's top-left corner, where they take the click. Each
    pass closes what is shown (a closing one slides out, a new one may come meanwhile)."""
    from playwright.sync_api import Error as PlaywrightError

    buttons = page.locator(".mantine-Notification-closeButton")

    def none_left() -> bool:
        for button in buttons.all():
            try:
                button.click(timeout=1000)
            except PlaywrightError:  # it closed itself meanwhile
                pass
        return buttons.count() == 0

    wait_for(none_left, timeout=60, every=0.3, what="the notifications to close")
