"""The dashboard driven through a real Chromium: the page loads with its controls,
controls change the server's state, a floor click places a package where clicked,
bad input gets a notification, export downloads the files, the scene is drawn, and
several browsers (each with its own camera) come and go without harm."""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytest.importorskip("playwright.sync_api")
from playwright.sync_api import Error as PlaywrightError  # noqa: E402

from tests.browser.conftest import (
    close_notifications,
    open_dashboard,
    scene_canvas,
    select,
    set_number,
    tab,
    text_input,  # noqa: E402
    type_then,
)
from ism_lab.methods import METHODS  # noqa: E402
from tests.dashboard_helpers import wait_for  # noqa: E402

pytestmark = pytest.mark.browser
SHARED_RGB = [int(METHODS["shared"].colour[i : i + 2], 16) for i in (1, 3, 5)]


def test_page_loads_with_its_controls(page):
    for label in ("Mode", "Layout", "Watch speed"):
        assert page.get_by_role("combobox", name=label).is_visible()
    assert page.get_by_label("Team size", exact=True).input_value() == "4"
    assert page.get_by_role("combobox", name="Mode").input_value() == "ISM-Shared"
    for button in ("Pause training", "Start new run", "Save checkpoint", "Load checkpoint"):
        assert page.get_by_role("button", name=button).count() == 1
    for name in ("Train", "World", "Export", "ISM", "Plots"):
        assert page.get_by_role("tab", name=name).count() == 1
    assert page.get_by_text("ISM-Global (everything in the world)").is_visible()
    assert page.get_by_text("ISM-Shared (what the robots saw)").is_visible()
    page.get_by_text("steps/s").first.wait_for()
    tab(page, "Plots")
    page.get_by_text("Average reward vs steps (Fig. 3)").wait_for()
    page.get_by_text("Losses and entropy").wait_for()


def test_mode_team_size_and_layout_change_the_server(page, dash):
    select(page, "Mode", "ISM-Global")
    wait_for(lambda: dash.state.mode == "global" and dash.live.mode == "global", what="mode to switch")
    wait_for(lambda: dash.trainers.info["global"].status.get("running"), what="ISM-Global to train")

    set_number(page, "Team size", 7)
    wait_for(lambda: dash.state.team_size == 7 and dash.live.n_robots == 7, what="team of 7")

    # Out of range: a notification in the browser, the value goes back, nothing else changes.
    set_number(page, "Team size", 40)
    page.get_by_text("team size must be a whole number from 1 to 16").first.wait_for()
    wait_for(lambda: page.get_by_label("Team size", exact=True).input_value() == "7", what="the field to reset")
    assert dash.state.team_size == 7 and dash.live.n_robots == 7

    select(page, "Layout", "office")
    wait_for(
        lambda: dash.state.layout == "office" and len(dash.live.snapshot()["walls"]) == 11, what="the office layout"
    )
    select(page, "Layout", "open")
    select(page, "Mode", "ISM-Shared")
    wait_for(lambda: dash.state.mode == "shared" and dash.state.layout == "open", what="back to the default")


def test_a_number_field_acts_once_when_committed_whole_or_not_at_all(page, dash):
    """Typing 12 into Team size is one change, to 12: no team of 1 on the way, one
    team_size event. Typing 99 is refused whole (no team of 9). Leaving the field commits
    as Enter does, and a bad value left behind is refused with a warning, never clamped
    (20 robots per floor do not become 16)."""
    start = dash.state.team_size
    run = Path(wait_for(lambda: dash.trainers.info[dash.state.mode].run_path, what="the trainer's run"))

    def team_events() -> list:
        path = run / "events.jsonl"
        rows = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
        return [r["value"] for r in rows if r["kind"] == "team_size"]

    before = len(team_events())
    type_then(page, "Team size", "12", "Enter")
    wait_for(lambda: dash.state.team_size == 12 and dash.live.n_robots == 12, what="a team of 12")
    wait_for(lambda: team_events()[before:] == [12], what="one team_size event, for 12")

    type_then(page, "Team size", "99", "Enter")
    page.get_by_text("team size must be a whole number from 1 to 16, got 99").first.wait_for()
    wait_for(lambda: page.get_by_label("Team size", exact=True).input_value() == "12", what="the field back at 12")
    type_then(page, "Team size", "20", "Tab")
    page.get_by_text(re.compile(r"team size must be a whole number from 1 to 16, got 20")).first.wait_for()
    wait_for(lambda: page.get_by_label("Team size", exact=True).input_value() == "12", what="the field back at 12")
    assert dash.state.team_size == 12 and dash.live.n_robots == 12

    tab(page, "Runs")
    robots = page.get_by_label("Robots per floor", exact=True)
    shown = robots.input_value()
    type_then(page, "Robots per floor", "20", "Tab")
    page.get_by_text(re.compile(r"robots per floor must be a whole number from 1 to 16, got 20")).first.wait_for()
    wait_for(lambda: robots.input_value() == shown, what="Robots per floor back as it was, not 16")
    assert dash.state.theatre.robots != 16

    tab(page, "Train")
    type_then(page, "Team size", str(start), "Tab")
    wait_for(lambda: dash.state.team_size == start, what=f"the team back at {start}")
    # every team_size event there is: 12 and back, nothing typed on the way (1, 9, 99, 2, 20, 16)
    wait_for(lambda: team_events()[before:] == [12, start], what="the second event")


def floor_click(page, dash, fx: float, fy: float):
    """Click the scene at fractions (fx, fy) of the canvas; the floor point the server
    computed from the browser's ray."""
    canvas = scene_canvas(page)
    close_notifications(page)  # an earlier test's notifications would take the click
    box = canvas.bounding_box()
    at = (box["x"] + fx * box["width"], box["y"] + fy * box["height"])
    assert page.evaluate("([x, y]) => document.elementFromPoint(x, y)?.tagName", at) == "CANVAS", at
    dash.last_click = None
    page.mouse.click(*at)
    return wait_for(lambda: dash.last_click, what="the click to reach the server")


def test_floor_click_places_a_package_where_clicked(page, dash):
    tab(page, "World")
    select(page, "Click tool", "Place package")
    wait_for(lambda: dash.state.tool == "package", what="the tool")
    # The camera looks straight down on the floor's centre, x to the right, y up.
    x, y = floor_click(page, dash, 0.5, 0.5)
    assert abs(x) < 3 and abs(y) < 3
    wait_for(
        lambda: np.min(np.linalg.norm(dash.live.snapshot()["packages"] - [x, y], axis=1)) < 1e-6,
        what="a package at the clicked point",
    )
    x2, y2 = floor_click(page, dash, 0.35, 0.35)
    assert x2 < -5 and y2 > 5
    wait_for(
        lambda: np.min(np.linalg.norm(dash.live.snapshot()["packages"] - [x2, y2], axis=1)) < 1e-6,
        what="a second package",
    )
    # Above the floor's top edge: refused with a notification, nothing placed.
    n = len(dash.live.snapshot()["packages"])
    _, y3 = floor_click(page, dash, 0.5, 0.02)
    assert y3 > 50
    page.get_by_text("is outside the floor").first.wait_for()
    assert len(dash.live.snapshot()["packages"]) <= n


def test_a_click_sent_to_the_training_worlds_reaches_the_trainers_next_rollout(page, dash):
    tab(page, "World")
    select(page, "Tools act on", "Training worlds only")
    select(page, "Click tool", "Place package")
    wait_for(lambda: dash.state.tool_target == "training" and dash.state.tool == "package", what="the target")
    seen = len(dash.trainers.info["shared"].changes)
    x, y = floor_click(page, dash, 0.6, 0.4)
    # the trainer process took it in every world of its batch that had the spot free
    landed = wait_for(lambda: dash.trainers.info["shared"].changes[seen:], what="the trainer to take it")[0]
    assert landed["kind"] == "place" and landed["object"] == "package" and landed["target"] == "training"
    assert (landed["x"], landed["y"]) == (round(x, 2), round(y, 2)) and landed["worlds"] > 0
    # it landed between two updates, and the next rollout was collected after it
    wait_for(lambda: dash.trainers.info["shared"].status["steps"] > landed["step"], what="the next rollout")
    # the World tab says where it landed
    page.get_by_text(re.compile(r"training worlds, step [\d,]+: place package .* in (all|\d+ of) ")).first.wait_for()
    # and the live world on screen was left as it was
    assert not (np.linalg.norm(dash.live.snapshot()["packages"] - [x, y], axis=1) < 0.05).any()
    select(page, "Tools act on", "Live and training worlds")
    wait_for(lambda: dash.state.tool_target == "both", what="the default target back")


def test_plots_draw_the_reward_curve(page, dash):
    wait_for(
        lambda: dash.history.modes["shared"].series("avg_reward")[0].size >= 2,
        timeout=120,
        what="two average-reward points (robot-episodes ending)",
    )
    tab(page, "Plots")
    chart = page.locator(".uplot").first  # the reward chart, built first
    chart.get_by_text("Average reward vs steps (Fig. 3)").wait_for()
    page.wait_for_timeout(1500)  # a plot refresh (2 Hz) after the tab is shown

    def shared_line_pixels():
        # the page's pixels where the chart is: an element screenshot waits for the chart
        # to hold still, and the browser rebuilds it whenever its axes change (on a loaded
        # machine, more often than such a screenshot completes)
        try:
            box = chart.bounding_box(timeout=5_000)
            shot = page.screenshot(clip=box) if box else None
        except PlaywrightError:
            return 0
        if shot is None:
            return 0
        img = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB")).astype(int)
        # ISM-Shared's colour, from the method table (the legend's marker is a few pixels of it too)
        return int((np.abs(img - SHARED_RGB).sum(-1) < 60).sum())

    # the legend marker alone is about 50 such pixels; a drawn curve adds well over 100
    wait_for(lambda: shared_line_pixels() > 120, timeout=60, what="the ISM-Shared curve on the chart")


def test_export_writes_the_files_and_downloads_them(page, dash):
    wait_for(lambda: dash.history.modes["shared"].rows, what="some metrics")
    tab(page, "Export")
    with page.expect_download(timeout=60_000) as info:
        page.get_by_role("button", name="Export run summary").click()
    download = info.value
    data = Path(download.path()).read_bytes()
    names = zipfile.ZipFile(io.BytesIO(data)).namelist()
    assert sorted(Path(n).name for n in names) == ["curves.png", "metrics.csv", "summary.json", "summary.md"]
    folder = Path(dash.trainers.info["shared"].run_path) / "export"
    assert sorted(p.name for p in folder.iterdir()) == ["curves.png", "metrics.csv", "summary.json", "summary.md"]
    page.get_by_text("Last export:").wait_for()


def test_scene_screenshot_is_not_blank(page):
    canvas = scene_canvas(page)
    page.wait_for_timeout(2000)  # software WebGL: give it a few frames
    img = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB")).astype(int)
    assert img.std() > 10
    colours = {tuple(c) for c in img.reshape(-1, 3)[::7]}
    assert len(colours) > 50
    blue = (img[..., 2] > 150) & (img[..., 0] < 90) & (img[..., 1] < 140)  # the robots
    red = (img[..., 0] > 150) & (img[..., 1] < 80) & (img[..., 2] < 80)  # the trash
    assert blue.sum() > 30 and red.sum() > 10


def test_several_browsers_each_with_its_own_camera(chromium, dash, page):
    # Both pages at 1000x600, not 1600x1000: software WebGL draws every page on the same
    # cores, and with two full-size scenes the second page took 20-30 s to show its panel.
    small = {"width": 1000, "height": 600}
    page.set_viewport_size(small)
    other = open_dashboard(chromium, dash, viewport=small)
    clients = dash.server.get_clients()
    assert {page.client_id, other.client_id} <= set(clients)
    # Zoom in the second browser only.
    box = scene_canvas(other).bounding_box()
    other.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    for _ in range(5):
        other.mouse.wheel(0, -400)
        other.wait_for_timeout(100)

    def cam(cid):
        return np.asarray(dash.server.get_clients()[cid].camera.position)

    wait_for(lambda: np.linalg.norm(cam(other.client_id) - cam(page.client_id)) > 1.0, what="cameras to differ")

    # The second browser goes away mid-stream: the server and the first browser go on.
    frames, errors = dash.scene.frames, list(dash.errors)
    other.context.close()
    wait_for(lambda: other.client_id not in dash.server.get_clients(), what="the disconnect")
    wait_for(lambda: dash.scene.frames > frames + 30, what="more scene frames")
    assert dash.errors == errors and dash._thread.is_alive()
    steps = dash.trainers.info["shared"].status["steps"]
    wait_for(lambda: dash.trainers.info["shared"].status["steps"] > steps, what="training to go on")
    set_number(page, "Team size", 5)
    wait_for(lambda: dash.state.team_size == 5, what="the first browser to still drive the server")


# -- the Network tab (ISM-Shared over a lossy network; occlusion) ----------------------
# In this module, after the others, to share its dashboard (a second one would cost half
# a minute on two loaded cores); each test leaves the network perfect again.


def _grey_pixels(img: np.ndarray) -> int:
    """Neutral mid-grey pixels: the ISM panel's age hatching (its cell lines are 215,
    its tints are coloured), none on a perfect network."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    grey = (np.abs(r - g) < 14) & (np.abs(g - b) < 14) & (r > 40) & (r < 212)  # cell lines: 215
    return int(grey.sum())


def _shot(locator) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(locator.screenshot())).convert("RGB")).astype(int)


def test_network_controls_act_and_the_ism_panel_shows_the_hub(page, dash):
    from ism_lab.dashboard.ism_panel import HUB_LABEL, SHARED_LABEL

    shared = page.get_by_text(SHARED_LABEL).locator("xpath=following-sibling::*[1]//img")
    page.wait_for_timeout(1000)
    before = _grey_pixels(_shot(shared))
    tab(page, "Network")
    set_number(page, "Upload drop", 0.5)
    wait_for(lambda: dash.state.comm["drop"] == 0.5 and dash.live.env.hub is not None, what="drop 0.5 on the server")
    wait_for(lambda: dash.trainers.info["shared"].status.get("comm", {}).get("drop") == 0.5, what="the trainer")
    page.get_by_text(HUB_LABEL).wait_for()
    page.get_by_text("Hub: holds uploads of").first.wait_for()
    held = page.get_by_text(HUB_LABEL).locator("xpath=following-sibling::*[1]//img")
    wait_for(lambda: _grey_pixels(_shot(held)) > before + 2000, what="hatched (aged) cells in ISM-Shared")

    # A bad value: a notification, the field goes back, nothing changes.
    set_number(page, "Upload drop", 1.5)
    page.get_by_text("upload drop must be a probability from 0 to 1").first.wait_for()
    wait_for(
        lambda: page.get_by_label("Upload drop", exact=True).input_value() in ("0.5", "0.50"), what="the field to reset"
    )
    assert dash.state.comm["drop"] == 0.5
    set_number(page, "Upload delay", 3)
    wait_for(lambda: dash.state.comm["delay"] == 3, what="delay 3")
    text_input(page, "Max age").fill("40")
    text_input(page, "Max age").press("Enter")
    wait_for(lambda: dash.state.comm["max_age"] == 40, what="max age 40")

    page.get_by_role("checkbox", name="Walls block the view").check()
    wait_for(lambda: dash.state.occlusion and dash.live.occlusion, what="occlusion on")
    page.get_by_role("button", name="Perfect network").click()
    page.get_by_role("checkbox", name="Walls block the view").uncheck()
    wait_for(
        lambda: dash.state.comm["drop"] == 0 and dash.live.env.hub is None and not dash.state.occlusion,
        what="back to a perfect network",
    )
    page.get_by_text(SHARED_LABEL).wait_for()
    assert text_input(page, "Max age").input_value() == ""


def test_a_field_committed_within_moments_of_typing_keeps_what_was_typed(page, dash):
    """viser's page sends every control's messages through one 50 ms throttle that keeps
    only the latest: Enter within 50 ms of the last keystroke sent the submit and dropped
    the value typed, so the field committed what it held before (a fast typist's Enter;
    a loaded machine's). Typed and submitted in one moment, the value arrives whole."""
    tab(page, "Network")
    text_input(page, "Max age").evaluate(
        """(input) => {
            const set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
            for (const typed of ["3", "33"]) {  // two keystrokes and Enter, as fast as a script types
                set.call(input, typed);
                input.dispatchEvent(new Event("input", {bubbles: true}));
            }
            input.form.requestSubmit();
        }"""
    )
    wait_for(lambda: dash.state.comm["max_age"] == 33, what="max age 33, as typed")
    text_input(page, "Max age").fill("")
    text_input(page, "Max age").press("Enter")
    wait_for(lambda: dash.state.comm["max_age"] is None, what="max age back to never")


def test_an_offline_robot_is_drawn_dark(page, dash):
    from ism_lab.dashboard.scene import OFFLINE

    canvas = scene_canvas(page)
    page.wait_for_timeout(1500)

    def dark(img):
        return int((img.max(axis=-1) < 70).sum())  # nothing else in the scene is this dark

    before = dark(_shot(canvas))
    tab(page, "Network")
    text_input(page, "Offline robots").fill("0, 2")
    text_input(page, "Offline robots").press("Enter")
    wait_for(lambda: dash.state.comm["offline"] == [0, 2], what="robots 0 and 2 offline")
    wait_for(
        lambda: np.asarray(dash.scene.robots.handle.batched_colors)[[0, 2]].tolist() == [list(OFFLINE)] * 2,
        what="their scene colour",
    )
    wait_for(lambda: dark(_shot(canvas)) > before + 250, what="two dark robots on screen")
    # A robot the team does not have: refused in the browser, the text goes back.
    text_input(page, "Offline robots").fill("0, 9")
    text_input(page, "Offline robots").press("Tab")
    page.get_by_text("robot 9 does not exist").first.wait_for()
    wait_for(lambda: text_input(page, "Offline robots").input_value() == "0, 2", what="the text")
    assert dash.state.comm["offline"] == [0, 2]
    page.get_by_role("button", name="Perfect network").click()
    wait_for(lambda: dash.state.comm["offline"] == [] and dash.live.env.hub is None, what="everyone online")


def test_a_schedule_played_in_the_world_tab_shows_its_team_in_the_train_tab(page, dash, tmp_path):
    """The Train tab's Team size shows what a schedule played live made of the trainer's team."""
    team = 3 if dash.state.team_size != 3 else 5
    path = tmp_path / "team.yaml"
    path.write_text(f"- step: 0\n  change: {{kind: team_size, value: {team}}}\n")
    tab(page, "World")
    text_input(page, "Schedule file").fill(str(path))
    text_input(page, "Schedule file").press("Enter")
    wait_for(lambda: dash.state.schedule_file == str(path), what="the schedule file")
    page.get_by_role("button", name="Play schedule").click()
    wait_for(lambda: dash.trainers.info["shared"].status.get("team_size") == team, timeout=120, what="the trainer")
    tab(page, "Train")
    wait_for(
        lambda: page.get_by_label("Team size", exact=True).input_value() == str(team), what="the Train tab's team size"
    )
    assert dash.state.team_size == team and dash.live.n_robots == team
