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
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.network import NetworkActions

Handler = Callable[..., None]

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
}
