"""What a controller is given: the `Context`, never the whole dashboard.

A controller (one per tab: actions.py, network.py, watch_actions.py, arena_actions.py,
record_actions.py) holds the handlers of its commands, which the command table
(command_table.py) names. It reads and changes the state, the stage (what the scene
shows, and the live world) and the trainers; it tells browsers with `notify` and sends
files with `download`; it puts a view on screen with `show`. What it needs of another
controller it is handed when it is made (server.py builds them). Every handler runs on
the loop thread; another thread only ever `submit`s a command.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ism_lab.errors import UserError

if TYPE_CHECKING:
    from ism_lab.dashboard.experiments import Experiments
    from ism_lab.dashboard.history import History
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.panels import Panels
    from ism_lab.dashboard.settings import DashboardConfig
    from ism_lab.dashboard.stage import Stage
    from ism_lab.dashboard.state import LiveState
    from ism_lab.dashboard.trainers import TrainerPool
    from ism_lab.dashboard.views import View


@dataclass
class Context:
    cfg: DashboardConfig
    state: LiveState  # what the user set
    stage: Stage  # the view on screen and the others kept; the live world
    trainers: TrainerPool  # each mode's trainer process
    history: History  # each mode's metrics, for the plots and the export
    experiments: Experiments  # the experiment each mode runs with here
    panels: Panels  # the controls
    runs_root: Path  # this dashboard's runs (what it writes goes under it)
    watch_paths: list[Path]  # the watched folders, read only
    notify: Callable[..., None]  # notify(client, text, error=False, title=None): a message in the browser(s)
    download: Callable[..., None]  # download(client, name, data): a file for the browser(s) to save
    submit: Callable[..., None]  # submit(Cmd, client, **args): for other threads, to hand results back
    # show(view, client, why): `view` on screen; the recording of the one it replaces
    # is saved (saying `why`) and a video of it stops
    show: Callable[..., None]


class Controller:
    """The handlers of one tab. Its public methods are exactly its command handlers (a
    test checks that each is in the command table); helpers start with `_`."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.state = ctx.state
        self.stage = ctx.stage
        self.trainers = ctx.trainers
        self.notify = ctx.notify

    @property
    def live(self) -> LiveWorld:
        """The training world."""
        return self.stage.live

    def _need_training(self) -> None:
        if not self.state.theatre.training_started:
            raise UserError("nothing is training yet: press Start training (Train tab) first")

    def _show(self, view: View, client=None, why: str | None = "the scene changed") -> None:
        self.ctx.show(view, client, why)
