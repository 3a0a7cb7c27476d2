"""The one table of the dashboard's commands: each name (`commands.Cmd`) and the
controller method that applies it. The loop looks a queued command up here and nowhere
else; `tests/test_dashboard_commands.py` checks that every name has a handler and every
handler a name, so a command added on one side only fails there, not in a browser.

A handler is a public method of one of the controllers (context.py), called on the
loop thread as `handler(controller, client, **args)`; `bind` pairs each with the
controller the dashboard made of its class.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

from ism_lab.dashboard.actions import ExportController, TrainController, WorldController
from ism_lab.dashboard.arena_actions import ArenaController
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.context import Controller
from ism_lab.dashboard.network_actions import NetworkController
from ism_lab.dashboard.record_actions import RecordController
from ism_lab.dashboard.watch_actions import RunsController

Handler = Callable[..., None]

# The controllers whose public methods are the handlers (one per tab; recording and
# replay are the Record button's and the timeline's).
CONTROLLERS: tuple[type[Controller], ...] = (
    TrainController,
    WorldController,
    NetworkController,
    ExportController,
    RunsController,
    ArenaController,
    RecordController,
)

COMMANDS: dict[Cmd, Handler] = {
    # the Train tab
    Cmd.MODE: TrainController.set_mode,
    Cmd.TEAM_SIZE: TrainController.set_team_size,
    Cmd.LAYOUT: TrainController.set_layout,
    Cmd.SPEED: TrainController.set_speed,
    Cmd.TOGGLE_PAUSE: TrainController.toggle_pause,
    Cmd.PAUSE: TrainController.set_paused,
    Cmd.TRAIN_ALL: TrainController.set_train_all,
    Cmd.SEED: TrainController.set_seed,
    Cmd.NEW_RUN: TrainController.start_new_run,
    Cmd.SAVE: TrainController.save_checkpoint,
    Cmd.SELECT_CHECKPOINT: TrainController.select_checkpoint,
    Cmd.LOAD: TrainController.load_checkpoint,
    # the World tab and clicks on the scene
    Cmd.TOOL: WorldController.set_tool,
    Cmd.CLICK: WorldController.click,
    Cmd.RESPAWN: WorldController.respawn_items,
    Cmd.TOOL_TARGET: WorldController.set_tool_target,
    Cmd.SCHEDULE_FILE: WorldController.set_schedule_file,
    Cmd.PLAY_SCHEDULE: WorldController.play_schedule,
    Cmd.OVERLAY: WorldController.set_overlay,
    Cmd.OVERLAY_LAYER: WorldController.set_overlay_layer,
    # the Network tab
    Cmd.COMM: NetworkController.change_comm,
    Cmd.PERFECT_NETWORK: NetworkController.perfect_network,
    Cmd.OCCLUSION: NetworkController.set_occlusion,
    # the Export tab
    Cmd.EXPORT: ExportController.export,
    Cmd.EXPORTED: ExportController.show_export,
    Cmd.EXPORT_VIDEO: RecordController.export_video,
    Cmd.VIDEO_FORMAT: RecordController.set_video_format,
    Cmd.VIDEO_LENGTH: RecordController.set_video_length,
    Cmd.VIDEO_ISM: RecordController.set_video_ism,
    Cmd.VIDEO_DONE: RecordController.video_done,
    # the Runs tab
    Cmd.RUNS_FILTER: RunsController.filter_runs,
    Cmd.RUNS_SORT: RunsController.sort_runs,
    Cmd.SELECT_POLICY: RunsController.select_policy,
    Cmd.PLAY: RunsController.play,
    Cmd.SHOW_TRAINING: RunsController.show_training,
    Cmd.WATCH_ROBOTS: RunsController.set_watch_robots,
    Cmd.WORLD_SEED: RunsController.set_world_seed,
    Cmd.DETERMINISTIC: RunsController.set_deterministic,
    Cmd.TRAIN_FROM_HERE: RunsController.train_from_here,
    Cmd.RESCAN: RunsController.rescan,
    # the Arena tab
    Cmd.ARENA_ADD: ArenaController.arena_add,
    Cmd.ARENA_CLEAR: ArenaController.arena_clear,
    Cmd.ARENA_START: ArenaController.arena_start,
    Cmd.ARENA_STOP: ArenaController.arena_stop,
    Cmd.ARENA_ISM_FLOOR: ArenaController.arena_ism_floor,
    Cmd.ARENA_LAYOUT: ArenaController.arena_layout,
    Cmd.ARENA_EXPORT: ArenaController.arena_export,
    # recording and replay
    Cmd.RECORD: RecordController.record,
    Cmd.SELECT_RECORDING: RecordController.select_recording,
    Cmd.REPLAY: RecordController.replay,
    Cmd.REPLAY_PLAY: RecordController.replay_play,
    Cmd.REPLAY_SEEK: RecordController.replay_seek,
    Cmd.REPLAY_BACK: RecordController.replay_back,
    Cmd.REPLAY_FORWARD: RecordController.replay_forward,
    Cmd.REPLAY_SPEED: RecordController.replay_speed,
    Cmd.REPLAY_CLOSE: RecordController.replay_close,
}


def bind(controllers: list[Controller]) -> dict[Cmd, Handler]:
    """Each command's handler bound to the controller of its class (one of each)."""
    owner: dict[Callable[..., None], Controller] = {}
    for c in controllers:
        for f in vars(type(c)).values():
            if inspect.isfunction(f):
                owner[f] = c
    missing = sorted({f.__qualname__ for f in COMMANDS.values() if f not in owner})
    if missing:
        raise TypeError(f"no controller was made for the handlers {', '.join(missing)}")
    return {cmd: f.__get__(owner[f]) for cmd, f in COMMANDS.items()}
