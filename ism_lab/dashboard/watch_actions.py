"""The Runs tab's controller: the catalog's listing (filter, sort, pick), playing a
policy in a world of its own, back to training, "Train from here".

Every handler runs on the loop thread, checks everything first and raises `UserError`
before changing anything, so a refusal leaves the scene, the state and the trainers as
they were.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from ism_lab.config import MODES, ExperimentConfig
from ism_lab.dashboard.context import Context, Controller
from ism_lab.dashboard.inputs import whole
from ism_lab.dashboard.live_world import LiveWorld
from ism_lab.dashboard.runs_tab import LAYOUT_FILTERS, SORTS
from ism_lab.dashboard.settings import GUI_MAX_TEAM, MODE_LABELS
from ism_lab.dashboard.trainer_messages import TrainerCommand
from ism_lab.dashboard.views import WatchingView
from ism_lab.errors import UserError
from ism_lab.theatre import catalog as cat
from ism_lab.theatre.players import Player, load_player

if TYPE_CHECKING:
    from ism_lab.theatre.catalog import PolicyEntry

FILTERS = {"layout": tuple(v for v in LAYOUT_FILTERS.values() if v), "mode": MODES}


class RunsController(Controller):
    """The Runs tab: what is listed, what plays, and training from a listed run."""

    def __init__(self, ctx: Context, show_recordings: Callable[[], None]) -> None:
        super().__init__(ctx)
        self.cfg = ctx.cfg
        self.panels = ctx.panels
        self.runs_root = ctx.runs_root
        self.watch_paths = ctx.watch_paths
        self._show_recordings = show_recordings  # the Runs tab's recordings (record_actions.py)
        self.catalog: list[PolicyEntry] = []
        self.catalog_problems: list[str] = []  # the watched folders that could not be read, and why

    # -- the listing ------------------------------------------------------------------------
    def filter_runs(self, client, **which) -> None:
        for key, v in which.items():
            if key not in FILTERS:
                raise UserError(f"the listing filters by {' or '.join(FILTERS)}, not {key!r}")
            if v is not None and v not in FILTERS[key]:
                raise UserError(f"unknown {key} {v!r}; use one of {', '.join(FILTERS[key])}")
        for key, v in which.items():
            setattr(self.state.theatre, f"filter_{key}", v)
        self._show_listing()

    def sort_runs(self, client, value) -> None:
        if value not in SORTS:
            raise UserError(f"cannot sort by {value!r}; use one of: {', '.join(SORTS)}")
        self.state.theatre.sort = value
        self._show_listing()

    def select_policy(self, client, key) -> None:
        if key is None:  # the empty list's placeholder
            return
        entry = cat.find(self.catalog, key)
        self.state.theatre.selected = entry.key
        self._show_listing()

    def rescan(self, client) -> None:
        """Look again: new runs (a trainer's, a sweep that went on) and new recordings."""
        before = len(self.catalog)
        self._scan()
        self._show_recordings()
        self.notify(client, f"{len(self.catalog)} policies ({len(self.catalog) - before:+d})")

    # -- watching ---------------------------------------------------------------------------
    def play(self, client, key: str | None = None) -> None:
        """The picked policy plays in a world of its own experiment."""
        entry = self._entry(key)
        t = self.state.theatre
        player = self._player(entry, t.world_seed)
        # the policy's own team until the user sets one; refuses a world the policy does not fit
        world = LiveWorld.for_player(player, n_robots=t.robots, seed=t.world_seed)
        self.stage.watching = WatchingView(world)
        t.watching, t.selected = entry.key, entry.key
        self._show(self.stage.watching, client)
        self._show_listing()

    def show_training(self, client) -> None:
        if self.stage.shown is self.stage.training:
            return
        self._show(self.stage.training, client)

    def set_watch_robots(self, client, value) -> None:
        n = whole("robots per floor", value, 1, GUI_MAX_TEAM)
        self.stage.shown.set_robots(n)  # the watched world or every arena floor, or refused
        self.state.theatre.robots = n

    def set_world_seed(self, client, value) -> None:
        seed = whole("world seed", value, 0, 2**31 - 1)
        # the watched world starts again; an arena is built anew on the new world (or refused)
        if self.stage.shown.reseed(seed):
            self._show(self.stage.shown, None, "the arena started again on a new world seed")
        self.state.theatre.world_seed = seed

    def set_deterministic(self, client, value) -> None:
        if not isinstance(value, bool):
            raise UserError(f"most likely actions: expected on or off, got {value!r}")
        self.state.theatre.deterministic = value
        for view in self.stage.kept():  # the watched policy and the arena's floors
            view.set_deterministic(value)

    # -- training ---------------------------------------------------------------------------
    def train_from_here(self, client, key: str | None = None) -> None:
        """Copy the picked run into the dashboard's runs folder and train the copy, with
        the run's own experiment, from its newest checkpoint. The original is only read."""
        entry = self._entry(key)
        entry.check_trainable()
        cfg = ExperimentConfig.model_validate(entry.config)
        steps = int(entry.steps or 0)
        target = max(cfg.ppo.max_steps, self.cfg.target_steps)
        if steps >= target:
            target = steps + self.cfg.target_steps
        cfg = cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"max_steps": target})})
        run = cat.copy_run_for_training(entry, self.runs_root, self.watch_paths)
        _, ckpt = run.load_last_checkpoint()
        mode = cfg.mode
        instead = self.stage.shown.instead  # what the scene showed, said when it switches
        left = "" if instead is None else f"; the scene shows the training now, no longer {instead}"
        # the state, the training world and the trainers follow the run's experiment
        self.ctx.experiments.copied[mode] = cfg
        s = self.state
        s.mode, s.layout, s.team_size, s.seed = mode, cfg.layout, cfg.world.n_robots, cfg.seed
        s.comm, s.occlusion = cfg.comm.model_dump(mode="json"), cfg.world.sensing.occlusion
        self.stage.replace_live(LiveWorld(cfg, cfg.layout, mode, cfg.world.n_robots, s.seed))
        for other in MODES:
            if other != mode:
                self.trainers.broadcast_to(
                    other,
                    TrainerCommand.CONFIGURE,
                    team_size=s.team_size,
                    layout=s.layout,
                    comm=s.comm,
                    occlusion=s.occlusion,
                )
        s.theatre.training_started = True
        s.paused = False
        self.trainers.restart(mode, resume=str(ckpt))
        self.trainers.apply(s.mode, s.paused, s.train_all)
        self._show(self.stage.training, client)
        self._scan()
        self.notify(
            client,
            f"Copied {entry.name} to {run.path} and training it from {ckpt.name} "
            f"({MODE_LABELS[mode]}, seed {cfg.seed}, up to {target:,} steps){left}",
        )

    # -- helpers ----------------------------------------------------------------------------
    def _entry(self, key: str | None) -> PolicyEntry:
        key = key or self.state.theatre.selected
        if not key:
            raise UserError("pick a policy in the Runs tab's list first")
        return cat.find(self.catalog, key)

    def _player(self, entry: PolicyEntry, seed: int) -> Player:
        """A player for the entry; a built-in scripted one plays on the training world's
        settings (layout, team, network, occlusion)."""
        return load_player(
            entry, experiment=self.ctx.experiments.training(), seed=seed, deterministic=self.state.theatre.deterministic
        )

    def _scan(self) -> None:
        """The catalog: this dashboard's own runs, then the watched folders, then random
        and greedy. A watched folder that went away since the start is left out, said once."""
        own: list[PolicyEntry] = []
        if self.runs_root.is_dir():
            try:
                own = cat.scan_path(self.runs_root)
            except UserError:
                own = []  # no runs yet
        found = {e.key: e for e in own}
        problems = []
        for path in self.watch_paths:
            try:
                for e in cat.scan_path(path):
                    found.setdefault(e.key, e)
            except UserError as exc:
                problems.append(str(exc))
        self.catalog = list(found.values()) + cat.builtin_entries()
        self.catalog_problems = problems
        self._show_listing()

    def _listing(self) -> list[PolicyEntry]:
        t = self.state.theatre
        shown = cat.filter_entries(self.catalog, layout=t.filter_layout, mode=t.filter_mode)
        by, descending = SORTS.get(t.sort, ("name", False))
        return cat.sort_entries(shown, by, descending)

    def _show_listing(self) -> None:
        t = self.state.theatre
        shown = self._listing()
        if t.selected not in {e.key for e in self.catalog}:  # gone (or none yet): the top row; a
            t.selected = shown[0].key if shown else None  # filter leaves it (Policy says it is hidden)
        selected = next((e for e in self.catalog if e.key == t.selected), None)
        where = ", ".join(f"`{p}`" for p in self.watch_paths) or "none"
        info = (
            f"Policies of this dashboard's runs (`{self.runs_root}`), of the watched folders ({where}, "
            "read only) and the scripted baselines."
        )
        if self.catalog_problems:
            info += "  \n" + "  \n".join(f"Not listed: {p}" for p in self.catalog_problems)
        self.panels.runs.show_listing(shown, len(self.catalog), t.selected, str(self.runs_root), selected, info)
