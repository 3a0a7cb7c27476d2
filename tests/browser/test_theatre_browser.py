"""The theatre through a real Chromium: a dashboard opened with --watch on a real sweep
output folder and a real run folder lists their policies and plays them, two of them
compete in the arena until its results table fills, and an episode is recorded and
replayed to a chosen decision with the ISM panel following."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

pytest.importorskip("playwright.sync_api")

from tests.browser.conftest import as_opened, fits, in_view, open_dashboard, select, tab, type_then  # noqa: E402
from tests.dashboard_helpers import dashboard_config, free_port, wait_for  # noqa: E402

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def dash(tmp_path_factory, theatre_sweep, theatre_run):
    from ism_lab.dashboard.server import Dashboard

    d = Dashboard(
        dashboard_config(tmp_path_factory.mktemp("theatre_browser")),
        host="127.0.0.1",
        port=free_port(),
        watch=[theatre_sweep, theatre_run],
    )
    d.start()
    yield d
    d.stop()


@pytest.fixture(scope="module")
def module_page(chromium, dash):
    p = open_dashboard(chromium, dash)
    p.page_errors = []
    p.on("pageerror", lambda e: p.page_errors.append(str(e)))
    yield p
    p.context.close()


@pytest.fixture
def page(module_page):
    """The module's one page as it opened (as conftest's `page`), with no page errors
    yet: each test counts its own."""
    module_page.page_errors.clear()
    return as_opened(module_page)


def test_a_watched_run_is_listed_and_plays(page, dash):
    # nothing trains: the status says so and the button offers to start
    page.get_by_text("Not training").first.wait_for()
    assert page.get_by_role("button", name="Start training").count() == 1
    page.get_by_text("Scene: watching").first.wait_for()
    tab(page, "Runs")
    table = page.locator("[data-testid=runs-table]")
    table.wait_for()
    text = table.inner_text()
    for name in ("global_run", "open_local_seed0", "open_shared_seed0", "greedy", "random"):
        assert name in text
    assert "ISM-Global" in text and "final avg reward" in text
    select(page, "Policy", "global_run")
    wait_for(
        lambda: dash.state.theatre.selected and "global_run" in dash.state.theatre.selected,
        what="the pick to reach the server",
    )
    page.get_by_role("button", name="Play in the live world").click()
    wait_for(lambda: dash.watched is not None and dash.watched.player.name == "global_run", what="global_run to play")
    page.get_by_text("Scene: watching global_run").first.wait_for()
    # its own team of 3, moving in the scene
    wait_for(lambda: len(dash.scene.robots.handle.batched_positions) == 3, what="its three robots drawn")
    decisions = dash.watched.decisions
    wait_for(lambda: dash.watched.decisions > decisions + 5, what="global_run to play on")
    assert not dash.trainers.procs and page.page_errors == []


def test_what_is_chosen_is_what_plays_and_the_runs_table_fits(page, dash):
    """The Train tab says when the scene plays something else than its training; a click
    on a row picks that policy; a filter that hides the picked policy leaves it picked,
    and Policy says so; the table fits the panel, with what its scores mean under it."""
    tab(page, "Train")
    page.get_by_text("The scene plays the watched policy, not this training").first.wait_for()
    tab(page, "Runs")
    table = page.locator("[data-testid=runs-table]")
    assert fits(table), "the Runs table is wider than the panel"
    page.get_by_text("reward per robot per episode with the run's own team").first.wait_for()
    policy = page.get_by_role("combobox", name="Policy")
    table.locator("tr[data-policy='open_local_seed0']").click()
    wait_for(lambda: "open_local_seed0" in (dash.state.theatre.selected or ""), what="the row's policy picked")
    wait_for(lambda: policy.input_value() == "open_local_seed0", what="Policy to show the row's policy")
    select(page, "Show mode", "ISM-Global")
    wait_for(lambda: policy.input_value() == "open_local_seed0 (hidden by the filter)", what="Policy to keep it")
    assert "open_local_seed0" in dash.state.theatre.selected
    select(page, "Show mode", "all modes")
    wait_for(lambda: policy.input_value() == "open_local_seed0", what="the filter off")
    assert page.page_errors == []


def test_two_runs_compete_in_the_arena_and_the_table_fills(page, dash):
    tab(page, "Runs")
    for name in ("open_local_seed0", "open_shared_seed0"):
        select(page, "Policy", name)
        wait_for(lambda name=name: name in (dash.state.theatre.selected or ""), what=f"{name} picked")
        page.get_by_role("button", name="Add to arena").click()
    wait_for(lambda: len(dash.state.theatre.arena) == 2, what="two arena picks")
    # a team other than the one they trained with (4) is said, not silent
    type_then(page, "Robots per floor", "5", "Enter")
    wait_for(lambda: dash.state.theatre.robots == 5, what="5 robots per floor")
    tab(page, "Train")
    select(page, "Watch speed", "16x")
    tab(page, "Arena")
    page.get_by_role("button", name="Start arena").click()
    wait_for(lambda: dash.state.view == "arena", what="the arena")
    page.get_by_text("Scene: arena").first.wait_for()
    assert dash.arena_view.name_texts == ["open_local_seed0", "open_shared_seed0"]
    board = page.locator("[data-testid=arena-scoreboard]")
    board.wait_for()
    # the policies by name, where the floors' numbers were; the team said
    assert "open_local_seed0" in board.inner_text() and "open_shared_seed0" in board.inner_text()
    page.get_by_text("Every floor plays 5 robots; open_local_seed0 trained with 4").first.wait_for()
    rows = page.locator("[data-testid=arena-results] tbody tr")
    wait_for(lambda: rows.count() >= 4, timeout=120, what="two episodes of each floor in the results table")
    summary = page.locator("[data-testid=arena-summary]").inner_text()
    assert " to " in summary  # an interval, once a floor has two episodes
    for testid in ("arena-scoreboard", "arena-summary", "arena-results"):
        assert fits(page.locator(f"[data-testid={testid}]")), f"{testid} is wider than the panel"
    with page.expect_download() as dl:
        page.get_by_role("button", name="Export arena results").click()
    with zipfile.ZipFile(io.BytesIO(open(dl.value.path(), "rb").read())) as z:
        names = sorted(n.split("/")[-1] for n in z.namelist())
        data = json.loads(z.read(next(n for n in z.namelist() if n.endswith(".json"))))
        md = z.read(next(n for n in z.namelist() if n.endswith(".md"))).decode()
    assert names == ["arena.json", "arena.md"] and len(data["results"]) >= 4
    # the summary counts the episodes the table holds (it said "from 2 episodes")
    assert f"finished episodes ({len(data['results'])} in all)" in md, md
    page.get_by_role("button", name="Stop arena").click()
    wait_for(lambda: dash.state.view == "watching", what="back to the watched policy")
    tab(page, "Train")
    select(page, "Watch speed", "1x (real time)")
    assert page.page_errors == []


def test_an_episode_is_recorded_and_replayed_to_a_chosen_decision(page, dash):
    page.get_by_role("button", name="Record").click()
    wait_for(lambda: dash.recorder is not None and len(dash.recorder) > 30, what="30 recorded decisions")
    page.get_by_role("button", name="Stop recording").click()
    name = wait_for(
        lambda: dash.state.theatre.recording is None and dash.state.theatre.recording_selected,
        what="the recording to be saved",
    )
    tab(page, "Runs")
    page.get_by_role("button", name="Replay", exact=True).click()
    wait_for(lambda: dash.state.view == "replay" and dash.replay.name == name, what="the replay")
    page.get_by_text("Scene: replay").first.wait_for()
    # the timeline it opened is in view, not above the button out of sight
    wait_for(lambda: in_view(page.get_by_role("slider").first), what="the timeline in view")
    page.get_by_role("button", name="Pause replay").click()
    wait_for(lambda: not dash.state.theatre.replay_playing, what="the replay to pause")
    # scrub: the slider to its start, then ten decisions on with the keyboard, then one step
    slider = page.get_by_role("slider").first
    # the last decisions played may still be on their way to the slider: let them land first
    wait_for(
        lambda: slider.get_attribute("aria-valuenow") == str(dash.replay.cursor.position),
        what="the slider to show the paused decision",
    )
    slider.focus()
    slider.press("Home")
    wait_for(
        lambda: dash.replay.cursor.position == 0 and slider.get_attribute("aria-valuenow") == "0", what="decision 0"
    )
    for _ in range(10):
        slider.press("ArrowRight")
    wait_for(lambda: dash.replay.cursor.position == 10, what="decision 10")
    page.get_by_role("button", name="Step forward").click()
    wait_for(lambda: dash.replay.cursor.position == 11, what="decision 11")
    page.get_by_text(f"decision 11 / {dash.replay.cursor.last:,}").first.wait_for()
    wait_for(lambda: dash.isms_decision == 11, what="the ISM panel at decision 11")
    frame = dash.replay.recording.frame(11)
    wait_for(
        lambda: np.allclose(np.asarray(dash.scene.robots.handle.batched_positions)[:, :2], frame["robots"]),
        what="the scene at decision 11",
    )
    page.get_by_role("button", name="Step back").click()
    wait_for(lambda: dash.replay.cursor.position == 10, what="decision 10 again")
    page.get_by_role("button", name="Close replay").click()
    wait_for(lambda: dash.state.view == "watching", what="back to the watched policy")
    assert page.page_errors == []
