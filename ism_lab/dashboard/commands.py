"""The names of the dashboard's commands, and the queued command itself.

A GUI callback (or a test) calls `Dashboard.submit(Cmd.X, client, **args)`; the loop
thread applies it through the table in `command_table.py`, which gives every name here
exactly one handler. The names are attributes, so a misspelt one in the GUI code is an
AttributeError when the panels are built; a name given as text (tests, scripts) is
checked when it is submitted, and an unknown one raises at that call site: it is a
programming error, never something to show a user as a notification.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import viser


class Cmd(str, Enum):
    """Every command the dashboard applies (the value is what tests and scripts may
    write instead). `str` mixed in so a name compares equal to its text."""

    # the Train tab
    MODE = "mode"
    TEAM_SIZE = "team_size"
    LAYOUT = "layout"
    SPEED = "speed"
    TOGGLE_PAUSE = "toggle_pause"  # the Pause / Resume button
    PAUSE = "pause"  # value True pauses, False resumes: for scripts, which need no toggle
    TRAIN_ALL = "train_all"
    SEED = "seed"
    NEW_RUN = "new_run"
    SAVE = "save"
    SELECT_CHECKPOINT = "select_checkpoint"
    LOAD = "load"
    # the World tab and clicks on the scene
    TOOL = "tool"
    CLICK = "click"
    RESPAWN = "respawn"
    TOOL_TARGET = "tool_target"
    SCHEDULE_FILE = "schedule_file"
    PLAY_SCHEDULE = "play_schedule"
    OVERLAY = "overlay"
    OVERLAY_LAYER = "overlay_layer"
    # the Network tab
    COMM = "comm"
    PERFECT_NETWORK = "perfect_network"
    OCCLUSION = "occlusion"
    # the Export tab; EXPORTED is the export thread handing its folder back to the loop
    EXPORT = "export"
    EXPORTED = "exported"
    EXPORT_VIDEO = "export_video"
    VIDEO_FORMAT = "video_format"
    VIDEO_LENGTH = "video_length"
    VIDEO_ISM = "video_ism"
    VIDEO_DONE = "video_done"  # the video thread handing its file (or its failure) back to the loop
    # the Runs tab: the catalog's listing, watching a policy, training from a run
    RUNS_FILTER = "runs_filter"
    RUNS_SORT = "runs_sort"
    SELECT_POLICY = "select_policy"
    PLAY = "play"
    SHOW_TRAINING = "show_training"
    WATCH_ROBOTS = "watch_robots"
    WORLD_SEED = "world_seed"
    DETERMINISTIC = "deterministic"
    TRAIN_FROM_HERE = "train_from_here"
    RESCAN = "rescan"
    # the Arena tab
    ARENA_ADD = "arena_add"
    ARENA_CLEAR = "arena_clear"
    ARENA_START = "arena_start"
    ARENA_STOP = "arena_stop"
    ARENA_ISM_FLOOR = "arena_ism_floor"
    ARENA_LAYOUT = "arena_layout"
    ARENA_EXPORT = "arena_export"
    # recording (the button over the tabs) and the replay's timeline
    RECORD = "record"
    SELECT_RECORDING = "select_recording"
    REPLAY = "replay"
    REPLAY_PLAY = "replay_play"
    REPLAY_SEEK = "replay_seek"
    REPLAY_BACK = "replay_back"
    REPLAY_FORWARD = "replay_forward"
    REPLAY_SPEED = "replay_speed"
    REPLAY_CLOSE = "replay_close"

    def __str__(self) -> str:  # its text in messages, as StrEnum (Python 3.11+) would print
        return self.value


class UnknownCommand(ValueError):
    """A command name that is not a `Cmd`: a bug in the caller."""


def command_name(name: Cmd | str) -> Cmd:
    try:
        return Cmd(name)
    except ValueError:
        known = ", ".join(c.value for c in Cmd)
        raise UnknownCommand(f"unknown dashboard command {name!r}; the commands are: {known}") from None


@dataclass(init=False)
class Command:
    """One queued command. Built with an unknown name it raises (see `command_name`)."""

    name: Cmd
    client: viser.ClientHandle | None
    args: dict

    def __init__(self, name: Cmd | str, client: viser.ClientHandle | None, args: dict) -> None:
        self.name = command_name(name)
        self.client = client
        self.args = args
