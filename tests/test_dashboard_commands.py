"""The dashboard's commands and the trainer's messages are tables, not strings: every
command has exactly one handler and every handler a command, every control of the GUI
sends a command whose handler takes the arguments it sends, every trainer message has
its entry in the server, and a misspelt name is refused where it is written (a bug in
our code fails here, not in a user's browser)."""

from __future__ import annotations

import inspect

import pytest
import viser
from viser import GuiNumberHandle, GuiTextHandle

from ism_lab.config import MODES
from ism_lab.dashboard.command_table import COMMANDS, CONTROLLERS
from ism_lab.dashboard.commands import Cmd, Command, UnknownCommand
from ism_lab.dashboard.panels import Panels
from ism_lab.dashboard.server import TRAINER_MESSAGES
from ism_lab.dashboard.state import LiveState
from ism_lab.dashboard.trainer_messages import (
    TrainerCommand,
    TrainerMessage,
    UnknownTrainerName,
    trainer_command,
    trainer_message,
)
from tests.dashboard_helpers import free_port

# Commands no control of the panels sends, and who sends them instead.
NOT_FROM_A_CONTROL = {
    Cmd.CLICK: "a click on the scene (Dashboard._on_click)",
    Cmd.PAUSE: "scripts and tests (the button toggles)",
    Cmd.EXPORTED: "the export thread, when the files are written",
    Cmd.VIDEO_DONE: "the video thread, when the file is written",
}


def handlers_of(controller: type) -> set:
    """The controller's public methods: by its docstring, exactly its command handlers."""
    return {f for name, f in vars(controller).items() if inspect.isfunction(f) and not name.startswith("_")}


def test_every_command_has_a_handler_and_every_handler_a_command():
    assert set(COMMANDS) == set(Cmd), "a command without a handler, or a handler for no command"
    assert set(COMMANDS.values()) == set().union(*(handlers_of(m) for m in CONTROLLERS))
    assert len(set(COMMANDS.values())) == len(COMMANDS), "two commands share a handler"


def test_a_misspelt_command_is_refused_where_it_is_written():
    with pytest.raises(UnknownCommand, match="unknown dashboard command 'pasue'.*toggle_pause"):
        Command("pasue", None, {})
    with pytest.raises(AttributeError):
        Cmd.PASUE  # noqa: B018 - in our code a name is an attribute: a typo cannot even be submitted
    # The text of a name is as good as the name (tests and scripts write it).
    assert Command("team_size", None, {"value": 3}).name is Cmd.TEAM_SIZE
    assert f"{Cmd.TEAM_SIZE} failed" == "team_size failed"  # as the loop's notification reads


@pytest.fixture(scope="module")
def panels():
    """The real panels on a real viser server (no browser: nothing gets submitted)."""
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    state = LiveState.start(mode="shared", layout="open", team_size=4, seed=0)
    try:
        yield Panels(server, lambda *args, **kwargs: None, state)
    finally:
        server.stop()


def test_every_control_sends_a_command_whose_handler_takes_its_arguments(panels):
    for binding in panels.bindings:
        handler = COMMANDS[binding.command]
        args = {} if binding.is_button else binding.args(binding.handle.value)
        try:
            inspect.signature(handler).bind("dashboard", "client", **args)
        except TypeError as exc:
            pytest.fail(f"{binding.command} from {binding.handle.label!r} sends {args}: {exc}")
    click = inspect.signature(COMMANDS[Cmd.CLICK])
    click.bind("dashboard", "client", origin=(0.0, 0.0, 80.0), direction=(0.0, 0.0, -1.0))
    # ...and no command is unreachable: each is some control's, or its sender is named.
    assert {b.command for b in panels.bindings} | set(NOT_FROM_A_CONTROL) == set(Cmd)


def test_every_number_and_text_field_acts_when_committed_not_per_keystroke(panels):
    """viser sends a field's value on every keystroke: each number and text control sends
    its command from its form's submit (Enter, or leaving the field), never on_update."""
    fields = [b for b in panels.bindings if isinstance(b.handle, (GuiNumberHandle, GuiTextHandle))]
    assert {b.handle.label for b in fields} >= {
        "Team size",
        "Seed",
        "Upload drop",
        "Max age",
        "Offline robots",
        "Robots per floor",
        "World seed",
        "Video length (decisions)",
    }
    for b in fields:
        assert b.form is not None, b.handle.label
        assert b.handle.min is None and b.handle.max is None if isinstance(b.handle, GuiNumberHandle) else True, (
            f"{b.handle.label}: a min or max makes the browser clamp the value silently when the field is left"
        )


def test_every_control_shows_the_state_it_sends():
    """What a control shows is what its command sets: change the state, show it, and each
    control's value sends back exactly that state (a control left out of the table, or
    shown from the wrong field, fails here)."""
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        state = LiveState.start(mode="shared", layout="open", team_size=4, seed=0)
        panels = Panels(server, lambda *args, **kwargs: None, state)
        state.mode, state.layout, state.team_size, state.seed = "mappo", "office", 7, 5
        state.speed, state.train_all, state.tool, state.overlay = 4.0, True, "trash", "global"
        state.overlay_layer, state.occlusion = "robots", True
        state.comm = {**state.comm, "drop": 0.25, "delay": 3, "max_age": 12, "offline": [1, 3]}
        t = state.theatre
        t.sort, t.robots, t.world_seed, t.deterministic, t.filter_mode = "seed", 6, 9, True, "global"
        t.video_format, t.video_decisions, t.video_ism, t.arena_ism_floor = "gif", 120, True, 2
        panels.show_state(state)
        sent = {}
        for b in panels.bindings:
            if b.show is not None:
                sent.update({(b.command, k): v for k, v in b.args(b.handle.value).items()})
        assert sent[(Cmd.MODE, "value")] == "mappo" and sent[(Cmd.LAYOUT, "value")] == "office"
        assert sent[(Cmd.TEAM_SIZE, "value")] == 7 and sent[(Cmd.SEED, "value")] == 5
        assert sent[(Cmd.SPEED, "value")] == 4.0 and sent[(Cmd.TRAIN_ALL, "value")] is True
        assert sent[(Cmd.TOOL, "value")] == "trash" and sent[(Cmd.OVERLAY, "value")] == "global"
        assert sent[(Cmd.OVERLAY_LAYER, "value")] == "robots" and sent[(Cmd.OCCLUSION, "value")] is True
        assert sent[(Cmd.COMM, "drop")] == 0.25 and sent[(Cmd.COMM, "delay")] == 3
        assert panels.max_age.value == "12" and panels.offline.value == "1, 3"
        assert sent[(Cmd.RUNS_SORT, "value")] == "seed" and sent[(Cmd.WATCH_ROBOTS, "value")] == 6
        assert sent[(Cmd.WORLD_SEED, "value")] == 9 and sent[(Cmd.DETERMINISTIC, "value")] is True
        assert sent[(Cmd.RUNS_FILTER, "mode")] == "global" and sent[(Cmd.RUNS_FILTER, "layout")] is None
        assert sent[(Cmd.VIDEO_FORMAT, "value")] == "gif" and sent[(Cmd.VIDEO_LENGTH, "value")] == 120
        assert sent[(Cmd.VIDEO_ISM, "value")] is True and sent[(Cmd.ARENA_ISM_FLOOR, "value")] == 2
        # A value no label shows leaves the control as it was (a speed typed by a script).
        state.speed = 3.0
        panels.show_state(state)
        assert panels.speed.value == "4x"
    finally:
        server.stop()


def test_every_dropdown_option_becomes_a_value_the_handlers_know(panels):
    """Labels in the dropdowns, values in the commands: no option is left without one."""
    sent = {}
    for b in panels.bindings:
        for option in getattr(b.handle, "options", ()):
            sent[(b.handle.label, option)] = b.args(option)
    assert {sent[("Mode", label)]["value"] for label in panels.mode.options} == set(MODES)
    assert sent[("Watch speed", "1x (real time)")] == {"value": 1.0}
    assert sent[("Click tool", "Robot offline / online")] == {"value": "offline"}
    assert sent[("Floor overlay", "Off")] == {"value": None}
    assert sent[("Layout", "office")] == {"value": "office"}


def test_every_trainer_message_has_its_entry_in_the_server():
    assert set(TRAINER_MESSAGES) == set(TrainerMessage)


def test_every_trainer_command_has_its_handler_in_the_trainer():
    from ism_lab.dashboard.trainer_child import HANDLERS

    assert set(HANDLERS) | {TrainerCommand.STOP} == set(TrainerCommand)  # STOP ends the child's loop


def test_a_misspelt_trainer_command_or_message_is_refused():
    with pytest.raises(UnknownTrainerName, match="unknown trainer command 'pasue'.*resume"):
        trainer_command("pasue")
    with pytest.raises(UnknownTrainerName, match="unknown trainer message 'statsu'.*status"):
        trainer_message("statsu")
    # What goes on the queues is the plain text: the other end compares it with the name.
    assert trainer_command("pause") is TrainerCommand.PAUSE and TrainerCommand.PAUSE.value == "pause"
    assert trainer_message(TrainerMessage.STATUS) is TrainerMessage.STATUS and "status" == TrainerMessage.STATUS


def test_the_layout_controls_offer_every_layout_and_show_the_one_served():
    """Every layout in static_configs/layouts/ can be chosen (not a hand-kept three), and
    `serve --layout warehouse_aisles` shows warehouse aisles, not open."""
    from ism_lab.dashboard.arena_tab import ARENA_LAYOUTS
    from ism_lab.dashboard.runs_tab import LAYOUT_FILTERS
    from ism_lab.layouts import available_layouts

    assert "warehouse_aisles" in available_layouts()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        state = LiveState.start(mode="shared", layout="warehouse_aisles", team_size=4, seed=0)
        p = Panels(server, lambda *args, **kwargs: None, state)
        binding = next(b for b in p.bindings if b.handle is p.layout)
        sent = {option: binding.args(option)["value"] for option in p.layout.options}
        assert set(sent.values()) == set(available_layouts())
        assert p.layout.value == "warehouse aisles" and sent[p.layout.value] == "warehouse_aisles"
    finally:
        server.stop()
    assert {v for v in ARENA_LAYOUTS.values() if v} == set(available_layouts())
    assert {v for v in LAYOUT_FILTERS.values() if v} == set(available_layouts())
