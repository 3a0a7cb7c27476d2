"""The one table of the dashboard's commands: each name (`commands.Cmd`) and the
handler that applies it. The loop looks a queued command up here and nowhere else;
`tests/test_dashboard_commands.py` checks that every name has a handler and every
handler a name, so a command added on one side only fails there, not in a browser.

A handler is a method of one of the command mixins, called on the loop thread as
`handler(dashboard, client, **args)`.
"""

from __future__ import annotations

from typing import Callable

from ism_lab.dashboard.actions import Actions
from ism_lab.dashboard.arena_actions import ArenaActions
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.network import NetworkActions
from ism_lab.dashboard.record_actions import RecordActions
from ism_lab.dashboard.watch_actions import WatchActions

Handler = Callable[..., None]

# The mixins whose public methods are the handlers (each says so in its docstring).
MIXINS = (Actions, NetworkActions, WatchActions, ArenaActions, RecordActions)

COMMANDS: dict[Cmd, Handler] = {
    # the Train tab
    Cmd.MODE: Actions.set_mode,
    Cmd.TEAM_SIZE: Actions.set_team_size,
    Cmd.LAYOUT: Actions.set_layout,
    Cmd.SPEED: Actions.set_speed,
    Cmd.TOGGLE_PAUSE: Actions.toggle_pause,
    Cmd.PAUSE: Actions.set_paused,
    Cmd.TRAIN_ALL: Actions.set_train_all,
    Cmd.SEED: Actions.set_seed,
    Cmd.NEW_RUN: Actions.start_new_run,
    Cmd.SAVE: Actions.save_checkpoint,
    Cmd.SELECT_CHECKPOINT: Actions.select_checkpoint,
    Cmd.LOAD: Actions.load_checkpoint,
    # the World tab and clicks on the scene
    Cmd.TOOL: Actions.set_tool,
    Cmd.CLICK: Actions.click,
    Cmd.RESPAWN: Actions.respawn_items,
    Cmd.OVERLAY: Actions.set_overlay,
    Cmd.OVERLAY_LAYER: Actions.set_overlay_layer,
    # the Network tab
    Cmd.COMM: NetworkActions.change_comm,
    Cmd.PERFECT_NETWORK: NetworkActions.perfect_network,
    Cmd.OCCLUSION: NetworkActions.set_occlusion,
    # the Export tab
    Cmd.EXPORT: Actions.export,
    Cmd.EXPORTED: Actions.show_export,
    Cmd.EXPORT_VIDEO: RecordActions.export_video,
    Cmd.VIDEO_FORMAT: RecordActions.set_video_format,
    Cmd.VIDEO_LENGTH: RecordActions.set_video_length,
    Cmd.VIDEO_ISM: RecordActions.set_video_ism,
    Cmd.VIDEO_DONE: RecordActions.video_done,
    # the Runs tab
    Cmd.RUNS_FILTER: WatchActions.filter_runs,
    Cmd.RUNS_SORT: WatchActions.sort_runs,
    Cmd.SELECT_POLICY: WatchActions.select_policy,
    Cmd.PLAY: WatchActions.play,
    Cmd.SHOW_TRAINING: WatchActions.show_training,
    Cmd.WATCH_ROBOTS: WatchActions.set_watch_robots,
    Cmd.WORLD_SEED: WatchActions.set_world_seed,
    Cmd.DETERMINISTIC: WatchActions.set_deterministic,
    Cmd.TRAIN_FROM_HERE: WatchActions.train_from_here,
    Cmd.RESCAN: WatchActions.rescan,
    # the Arena tab
    Cmd.ARENA_ADD: ArenaActions.arena_add,
    Cmd.ARENA_CLEAR: ArenaActions.arena_clear,
    Cmd.ARENA_START: ArenaActions.arena_start,
    Cmd.ARENA_STOP: ArenaActions.arena_stop,
    Cmd.ARENA_ISM_FLOOR: ArenaActions.arena_ism_floor,
    Cmd.ARENA_LAYOUT: ArenaActions.arena_layout,
    Cmd.ARENA_EXPORT: ArenaActions.arena_export,
    # recording and replay
    Cmd.RECORD: RecordActions.record,
    Cmd.SELECT_RECORDING: RecordActions.select_recording,
    Cmd.REPLAY: RecordActions.replay,
    Cmd.REPLAY_PLAY: RecordActions.replay_play,
    Cmd.REPLAY_SEEK: RecordActions.replay_seek,
    Cmd.REPLAY_BACK: RecordActions.replay_back,
    Cmd.REPLAY_FORWARD: RecordActions.replay_forward,
    Cmd.REPLAY_SPEED: RecordActions.replay_speed,
    Cmd.REPLAY_CLOSE: RecordActions.replay_close,
}
