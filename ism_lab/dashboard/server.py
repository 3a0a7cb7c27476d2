"""The dashboard server: a viser GUI, a live world and the per-mode trainers, tied
together by ONE loop thread. `Dashboard` builds the pieces and runs the loop:

    the state      state.py      what the user set
    the stage      stage.py      the view on screen (views.py: training, a watched
                                 policy, the arena or a replay) and the others kept
    the panels     panels.py     the controls; their callbacks only enqueue
    the trainers   trainers.py   one process per mode
    controllers    actions.py, network_actions.py, watch_actions.py, arena_actions.py,
                   record_actions.py: one per tab, each given a `Context` (context.py)

GUI callbacks (viser runs them concurrently in a thread pool) and the export and video
threads only put commands on a queue; the loop applies them in order between frames,
so the live world, the state and the trainers are only ever touched by one thread and
need no locks. Each tick it: applies commands, reads the trainers' messages, advances
the view on screen at its speed, and sends a scene frame; the ISM panel and the plots
refresh at lower rates.

Both are looked up in explicit tables, never by name: a command's handler in
`command_table.COMMANDS`, a trainer message's in `TRAINER_MESSAGES` (end of this file).
"""

from __future__ import annotations

import os
import queue
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser
from viser import _messages as viser_messages  # pinned viser 1.1.1: see the share tunnel below

from ism_lab.config import MODES, load_experiment
from ism_lab.dashboard.actions import ExportController, TrainController, WorldController
from ism_lab.dashboard.arena_actions import ArenaController
from ism_lab.dashboard.arena_view import ArenaView
from ism_lab.dashboard.browsers import Browsers
from ism_lab.dashboard.command_table import bind
from ism_lab.dashboard.commands import Cmd, Command
from ism_lab.dashboard.context import Context
from ism_lab.dashboard.experiments import Experiments
from ism_lab.dashboard.history import History
from ism_lab.dashboard.ism_panel import IsmPanel
from ism_lab.dashboard.live_world import LiveWorld
from ism_lab.dashboard.network_actions import NetworkController
from ism_lab.dashboard.panels import Panels
from ism_lab.dashboard.plots import Plots
from ism_lab.dashboard.record_actions import RecordController
from ism_lab.dashboard.scene import Geometry, SceneView
from ism_lab.dashboard.settings import MODE_LABELS, DashboardConfig
from ism_lab.dashboard.stage import Stage
from ism_lab.dashboard.state import LiveState
from ism_lab.dashboard.status import status_markdown
from ism_lab.dashboard.trainer_messages import TrainerMessage
from ism_lab.dashboard.trainers import TrainerPool
from ism_lab.dashboard.views import ReplayView, Take, View
from ism_lab.dashboard.viser_fixes import install as install_viser_fixes
from ism_lab.dashboard.viser_fixes import set_value
from ism_lab.dashboard.watch_actions import RunsController
from ism_lab.errors import UserError
from ism_lab.layouts import load_layout
from ism_lab.theatre import catalog as cat
from ism_lab.theatre.arena import Arena

DECISIONS_PER_S = 10.0  # SPEC section 3: a robot decides every 0.1 s of simulated time
MAX_DECISIONS_PER_TICK = 50  # a slow tick must not snowball into a longer one


class Dashboard:
    """Builds the pieces (the state, the stage and its views, the panels, the trainers,
    one controller per tab) and runs the loop; what the commands do is the controllers'."""

    def __init__(
        self,
        cfg: DashboardConfig,
        host: str = "127.0.0.1",
        port: int = 8080,
        start_trainers: bool = True,
        watch: list[str | Path] | None = None,
    ) -> None:
        """`watch`: run folders and sweep output folders to list and play, read only. With
        any, no trainer starts until the user asks for training (as `start_trainers=False`),
        and the scene opens playing the first policy of the first folder."""
        self.cfg = cfg
        load_layout(cfg.layout)  # refuse a bad layout before anything starts
        exp = load_experiment(
            cfg.resolve(cfg.experiment),
            overrides={
                "layout": cfg.layout,
                "world.n_robots": cfg.team_size,
                "seed": cfg.seed,
                "ppo.max_steps": cfg.target_steps,
                **({"log.loggers": cfg.loggers} if cfg.loggers is not None else {}),
            },
        )
        self.runs_root = cfg.resolve(cfg.runs_dir)
        # The watched folders: each checked now (one clear message for a bad one, before
        # anything starts), and the dashboard's own runs folder must not lie inside one.
        self.watch_paths = [Path(p).expanduser().resolve() for p in watch or []]
        first_watched = [cat.scan_path(p) for p in self.watch_paths][:1]
        cat.ensure_outside(self.runs_root, self.watch_paths)
        if self.watch_paths:
            start_trainers = False
        # every mode starts with the team and layout asked for, and the experiment's network and occlusion
        self.state = LiveState.start(
            mode=cfg.mode,
            layout=cfg.layout,
            team_size=cfg.team_size,
            seed=cfg.seed,
            comm=exp.comm.model_dump(mode="json"),
            occlusion=exp.world.sensing.occlusion,
            train_all=cfg.train_all_modes,
            speed=cfg.watch_speed,
        )
        self.state.theatre.training_started = start_trainers
        self.experiments = Experiments(exp, self.state)
        # refuse, before anything starts, a mode to show or train that this experiment cannot run
        for mode in dict.fromkeys([cfg.mode, *cfg.start_modes, *(MODES if cfg.train_all_modes else ())]):
            self.experiments.for_mode(mode)
        self.history = History(MODES)
        self.commands: queue.Queue[Command] = queue.Queue()
        live = LiveWorld(exp, cfg.layout, cfg.mode, cfg.team_size, cfg.seed)
        geom = Geometry.from_config(exp.world, exp.ism)
        self.errors: list[str] = []  # unexpected exceptions in the loop (shown, logged, survived)

        install_viser_fixes()  # a thread race in viser's message buffers, and slow icons (viser_fixes.py)
        self.server = viser.ViserServer(host=host, port=port, label="ISM Lab", verbose=False)
        self.host = host
        self.port = self.server.get_port()  # a busy port silently becomes the next free one
        # No public share tunnel (share.viser.studio): it would publish the controls to
        # anyone, which is what binding to 127.0.0.1 and --allow-remote guard against.
        # The button is hidden (panels.py) and a client's request for one is ignored.
        self.server._websock_server.unregister_handler(viser_messages.ShareUrlRequest)
        self.browsers = Browsers(self.server)
        self.scene = SceneView(self.server, geom)
        self.arena_view = ArenaView(self.server, geom)
        self.panels = Panels(self.server, self.submit, self.state)
        with self.panels.ism_tab:
            self.ism_panel = IsmPanel(self.server.gui, exp.ism.grid)
        with self.panels.plots_tab:
            self.plots = Plots(self.server.gui, MODES)
        self._changes_read: tuple = (None, -1, [])  # (run folder, events.jsonl's size, steps)
        self.panels.place()
        self.stage = Stage(
            live, self.state, self.server, self.scene, self.arena_view, self.ism_panel, self.panels, geom
        )
        self.server.scene.on_click()(self._on_click)
        self.trainers = TrainerPool(MODES, self._trainer_spec, cfg.trainer_threads or exp.ppo.torch_threads)

        # one controller per tab, each given the context (context.py), not the dashboard
        ctx = Context(
            cfg=cfg,
            state=self.state,
            stage=self.stage,
            trainers=self.trainers,
            history=self.history,
            experiments=self.experiments,
            panels=self.panels,
            runs_root=self.runs_root,
            watch_paths=self.watch_paths,
            notify=self.notify,
            download=self.browsers.download,
            submit=self.submit,
            show=self._show,
        )
        self.train = TrainController(ctx)
        self.network = NetworkController(ctx)
        self.world = WorldController(ctx, self.network)
        self.export = ExportController(ctx)
        self.record = RecordController(ctx)
        self.runs = RunsController(ctx, self.record._show_recordings)
        self.arenas = ArenaController(ctx, self.runs)
        self.handlers = bind([self.train, self.network, self.world, self.export, self.record, self.runs, self.arenas])

        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="ism-lab-dashboard", daemon=True)
        self.ticks = 0
        self._frame_times: list[float] = []
        self.runs._scan()
        self.record._show_recordings()
        if first_watched:
            self._open_first(first_watched[0])
        self._draw()
        self.panels.show_state(self.state)
        self._show_theatre()
        self._update_status()
        if start_trainers:
            self.trainers.apply(self.state.mode, self.state.paused, self.state.train_all)
            for mode in cfg.start_modes:
                self.trainers.ensure(mode)  # starts paused unless it is meant to train

    def _open_first(self, entries: list) -> None:
        """--watch: the scene plays the first playable policy of the first folder named."""
        for entry in entries:
            if entry.playable:
                try:
                    self.runs.play(None, entry.key)
                    return
                except UserError as exc:
                    print(f"ism-lab serve: cannot play {entry.name}: {exc}", flush=True)
        print(f"ism-lab serve: {self.watch_paths[0]} holds no policy that can be played yet", flush=True)

    # -- what tests and describe() look at ----------------------------------------------------
    @property
    def live(self) -> LiveWorld:
        return self.stage.live

    @property
    def watched(self) -> LiveWorld | None:
        return None if self.stage.watching is None else self.stage.watching.world

    @property
    def arena(self) -> Arena | None:
        return self.arenas.arena

    @property
    def replay(self) -> ReplayView | None:
        return self.stage.replay

    @property
    def recorder(self) -> Take | None:
        return self.record.take

    @property
    def geom(self) -> Geometry:
        return self.stage.geom

    @property
    def isms(self) -> dict[str, np.ndarray] | None:
        return self.stage.isms

    @property
    def isms_decision(self) -> int | None:
        return self.stage.isms_decision

    @property
    def catalog(self) -> list:
        return self.runs.catalog

    def _listing(self) -> list:
        return self.runs._listing()

    @property
    def notices(self) -> list[tuple[str, bool]]:
        return self.browsers.notices

    @property
    def last_arena_export(self) -> Path | None:
        return self.arenas.last_arena_export

    # (tests set these to None, then wait for the next one)
    @property
    def last_export(self) -> Path | None:
        return self.export.last_export

    @last_export.setter
    def last_export(self, value: Path | None) -> None:
        self.export.last_export = value

    @property
    def last_video(self) -> Path | None:
        return self.record.last_video

    @last_video.setter
    def last_video(self, value: Path | None) -> None:
        self.record.last_video = value

    @property
    def last_click(self) -> tuple[float, float] | None:
        return self.world.last_click

    @last_click.setter
    def last_click(self, value: tuple[float, float] | None) -> None:
        self.world.last_click = value

    # -- the view on screen ------------------------------------------------------------------
    def _show(self, view: View, client=None, why: str | None = "the scene changed") -> None:
        """Put `view` on screen (the controllers' `show`): the recording of the one it
        replaces is saved, a video of it stops."""
        self.record._stop_recording(client, why)
        self.record._abort_capture("the scene changed")
        self.stage.show(view)
        self._guarded(self._update_isms)

    def _advance(self, steps: int) -> None:
        rec = self.record
        watched = rec.take is not None or rec.capture is not None
        self.stage.shown.advance(steps, self._after_decision if watched else None)

    def _after_decision(self, rewards) -> None:
        self.record._record_decision(rewards)
        self.record._captured_decision()

    def _draw(self, alpha: float = 1.0) -> None:
        self.stage.draw(alpha)
        self._count_frame()

    def _update_isms(self) -> None:
        self.stage.update_isms()

    def _show_theatre(self) -> None:
        self.stage.show_theatre({e.key: e.name for e in self.runs.catalog})

    def _show_scene_line(self) -> None:
        self.stage.show_scene_line()

    def _update_arena_numbers(self) -> None:
        self.stage.update_arena_numbers()

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}"

    # -- lifecycle --------------------------------------------------------------------------
    def start(self) -> Dashboard:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(10)
        self.trainers.stop()
        self.server.stop()

    def wait(self) -> None:
        while self._thread.is_alive():
            self._thread.join(0.5)

    # -- commands ---------------------------------------------------------------------------
    def submit(self, name: Cmd | str, client: viser.ClientHandle | None = None, **args) -> None:
        """Thread-safe: what GUI callbacks (and tests) call. An unknown name raises
        `UnknownCommand` here, in the caller, rather than later in the loop."""
        self.commands.put(Command(name, client, args))

    def _on_click(self, event) -> None:
        self.submit(Cmd.CLICK, event.client, origin=event.ray_origin, direction=event.ray_direction)

    def notify(self, client, text: str, error: bool = False, title: str | None = None) -> None:
        """A notification in one browser (or every browser when `client` is None)."""
        self.browsers.notify(client, text, error=error, title=title)

    def _apply(self, cmd: Command) -> None:
        self.handlers[cmd.name](cmd.client, **cmd.args)

    # -- trainer messages: one method each, in the table TRAINER_MESSAGES -------------------
    def _on_trainer(self, mode: str, kind: TrainerMessage, msg: dict) -> None:
        TRAINER_MESSAGES[kind](self, mode, msg)

    def _trainer_ready(self, mode: str, msg: dict) -> None:
        info = self.trainers.info[mode]
        info.run, info.run_path = msg["run"], msg["run_path"]

    def _trainer_status(self, mode: str, msg: dict) -> None:
        info = self.trainers.info[mode]
        info.status = msg
        info.run, info.run_path = msg["run"], msg["run_path"]
        # the trainer's whole setting: what the state holds for this mode follows it (a
        # command the trainer refused, or carried out its own way, such as a smaller team
        # that took its leaving robots' offline marks with them)
        self._adopt_setting(mode, msg)

    def _adopt_setting(self, mode: str, msg: dict) -> None:
        """The trainer's setting in `msg` (all of it, or what a change changed) for that
        mode's state and controls, but for the fields of commands still on their way to it
        (`trainer_process.InFlight`), whose values will overwrite the trainer's."""
        proc = self.trainers.procs.get(mode)
        later = proc.in_flight.fields_after(msg["handled"]) if proc is not None else set()
        if self.train._adopt(mode, msg["setting"], keep=later):
            self.panels.show_state(self.state)

    def _trainer_metrics(self, mode: str, msg: dict) -> None:
        self.history.add_metrics(mode, msg["row"])

    def _trainer_history(self, mode: str, msg: dict) -> None:
        self.history.replace(mode, msg["rows"])

    def _trainer_weights(self, mode: str, msg: dict) -> None:
        self.stage.live.load_weights(mode, msg["spec"], msg["state"], msg["steps"])

    def _trainer_checkpoints(self, mode: str, msg: dict) -> None:
        self.trainers.info[mode].checkpoints = msg["items"]
        if mode == self.state.mode:
            self.train._show_checkpoints(select=msg.get("saved"))

    def _trainer_notice(self, mode: str, msg: dict) -> None:
        self.notify(msg.get("client"), f"{MODE_LABELS[mode]}: {msg['text']}", error=bool(msg.get("error")))

    def _trainer_changed(self, mode: str, msg: dict) -> None:
        """An intervention landed in the mode's training worlds: the state takes what it
        changed of the trainer's setting (team, layout, network, occlusion) for that
        mode, and the controls show it; the World tab says where it landed. A
        notification too where it matters: some worlds could not take it, or it came
        from a schedule (nobody clicked)."""
        if msg.get("setting"):
            self._adopt_setting(mode, msg)
        event = msg["event"]
        self.trainers.info[mode].changes.append(event)
        line = f"{MODE_LABELS[mode]} training worlds, step {int(event.get('step', 0)):,}: {msg['text']}"
        self.panels.world_info.content = f"Last change: {line}"
        if event.get("skipped") or event.get("source") == "schedule":
            self.notify(msg.get("client"), line)

    def _trainer_probe(self, mode: str, msg: dict) -> None:
        """The server sends no probe; the answer is for a test that asked the trainer."""

    def _trainer_error(self, mode: str, msg: dict) -> None:
        self.trainers.info[mode].error = msg["text"]
        self.errors = (self.errors + [f"trainer {mode}: {msg['text']}"])[-20:]
        print(f"ism-lab serve: trainer {mode} failed: {msg['text']}\n{msg.get('trace', '')}", flush=True)
        self.notify(None, f"{MODE_LABELS[mode]} trainer stopped: {msg['text']}", error=True)

    # -- the loop ---------------------------------------------------------------------------
    def _trainer_spec(self, mode: str) -> dict:
        return {
            "experiment": self.experiments.for_mode(mode).model_dump(mode="json"),
            "runs_root": str(self.runs_root),
            "weights_every_s": self.cfg.weights_every_s,
            "nice": self.cfg.trainer_nice,
        }

    def _loop(self) -> None:
        period = 1.0 / self.cfg.scene_hz
        next_ism = next_plot = 0.0
        owed = 0.0  # live-world decisions due but not yet taken
        last = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            try:
                self._drain_commands()
                for mode, kind, msg in self.trainers.poll():
                    self._on_trainer(mode, kind, msg)
                speed = self.stage.shown.speed(self.state)
                owed = min(owed + (t0 - last) * DECISIONS_PER_S * speed, MAX_DECISIONS_PER_TICK) if speed else 0.0
                last = t0
                steps = int(owed)
                if steps:
                    self._advance(steps)
                    owed -= steps
            except Exception as exc:  # noqa: BLE001 - the server must survive a bug in one frame
                self._error(f"{type(exc).__name__}: {exc}")
                time.sleep(0.2)
            # Each view on its own: a failing panel must not freeze the scene or the others.
            if t0 >= next_ism:
                self._guarded(self._update_isms)
                next_ism = t0 + 1.0 / self.cfg.ism_hz
            self._guarded(self._draw, owed)
            self._guarded(self._show_scene_line)
            if t0 >= next_plot:
                self._guarded(self.plots.update, self.history, self.state.mode, self._change_steps())
                self._guarded(self._update_status)
                self._guarded(self._update_arena_numbers)
                next_plot = t0 + 1.0 / self.cfg.plot_hz
            self.ticks += 1
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))

    def _change_steps(self) -> list[int]:
        """The steps at which the mode on screen's run changed (events.jsonl), read again
        only when the file grew."""
        from ism_lab.interventions.changes import KINDS
        from ism_lab.rl.runs import read_events

        path = self.trainers.info[self.state.mode].run_path
        size = os.path.getsize(Path(path) / "events.jsonl") if path and (Path(path) / "events.jsonl").is_file() else -1
        if (path, size) != self._changes_read[:2]:
            steps = [int(e.get("step", 0)) for e in read_events(Path(path)) if e.get("kind") in KINDS] if path else []
            self._changes_read = (path, size, steps)
        return self._changes_read[2]

    def _guarded(self, fn, *args) -> None:
        try:
            fn(*args)
        except Exception as exc:  # noqa: BLE001
            self._error(f"{getattr(fn, '__name__', fn)}: {type(exc).__name__}: {exc}")

    def _error(self, text: str) -> None:
        """An unexpected exception: printed once per distinct message, kept (the last
        few) for `describe`, and survived."""
        if text not in self.errors:
            traceback.print_exc()
        self.errors = (self.errors + [text])[-20:]

    def _drain_commands(self) -> None:
        changed = False
        while True:
            try:
                cmd = self.commands.get_nowait()
            except queue.Empty:
                break
            try:
                self._apply(cmd)
            except UserError as exc:
                self.notify(cmd.client, str(exc), error=True)
            except Exception as exc:  # noqa: BLE001
                self._error(f"{cmd.name}: {type(exc).__name__}: {exc}")
                self.notify(cmd.client, f"{cmd.name} failed: {exc}", error=True)
            changed = True
        if changed:
            # Also after a refused command: puts a rejected value back in the control.
            self.panels.show_state(self.state)
            self._show_theatre()

    def _count_frame(self) -> None:
        now = time.perf_counter()
        self._frame_times = [t for t in self._frame_times if now - t < 2.0] + [now]

    @property
    def scene_rate(self) -> float:
        """Scene frames sent per second over the last two seconds."""
        times = self._frame_times
        return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 2 else 0.0

    def _update_status(self) -> None:
        mode = self.state.mode
        info = self.trainers.info[mode]
        if not self.state.theatre.training_started:
            self.panels.status.content = (
                "**Not training** (`--watch`): *Start training* (Train tab) trains here, *Train from here* "
                f"(Runs tab) goes on with a watched run; runs go to `{self.runs_root}`."
            )
            set_value(self.panels.progress, 0.0)
            self.panels.run_info.content = "Run folder: (none yet)"
            return
        snap = self.live.snapshot()
        text, progress = status_markdown(
            mode=mode,
            status=info.status,
            error=info.error,
            paused=self.state.paused,
            train_all=self.state.train_all,
            target=self.cfg.target_steps,
            scene_rate=self.scene_rate,
            live=(len(snap["robots"]), len(snap["packages"]), len(snap["trash"])),
            others={m: self.trainers.info[m].status.get("steps") for m in MODES if m != mode},
        )
        self.panels.status.content = text
        set_value(self.panels.progress, progress)
        self.panels.run_info.content = f"Run folder: `{info.run_path or '(starting)'}`"

    def describe(self) -> dict:
        """The server's state, for tests and the CLI: plain values only."""
        snap = self.live.snapshot()
        return {
            "state": self.state.plain(),
            "live_mode": self.live.mode,
            "live_robots": len(snap["robots"]),
            "live_packages": snap["packages"].copy(),
            "live_trash": snap["trash"].copy(),
            "layout_walls": len(snap["walls"]),
            "scene_frames": self.scene.frames,
            "trainers": {m: dict(i.status) for m, i in self.trainers.info.items()},
            "runs": {m: i.run_path for m, i in self.trainers.info.items()},
            "errors": list(self.errors),
            "notices": list(self.notices),
            "live_comm": self.live.env.comm.model_dump(mode="json"),
            "live_occlusion": self.live.occlusion,
            "live_hub": self.live.env.hub is not None,
            "view": self.state.view,
            "catalog": len(self.runs.catalog),
            "watching": None if self.watched is None else self.watched.player.name,
            "watched_robots": None if self.watched is None else self.watched.n_robots,
            "arena": None
            if self.arena is None
            else {
                "labels": self.arena.labels,
                "decisions": self.arena.decisions,
                "episodes": len(self.arena.results()),
            },
            "replay": None
            if self.replay is None
            else {
                "name": self.replay.name,
                "decision": self.replay.cursor.position,
                "length": self.replay.cursor.length,
            },
            "isms_decision": self.isms_decision,
        }


# What the loop does with each message from a trainer (a test checks every message has
# its entry).
TRAINER_MESSAGES: dict[TrainerMessage, Callable[[Dashboard, str, dict], None]] = {
    TrainerMessage.READY: Dashboard._trainer_ready,
    TrainerMessage.STATUS: Dashboard._trainer_status,
    TrainerMessage.METRICS: Dashboard._trainer_metrics,
    TrainerMessage.HISTORY: Dashboard._trainer_history,
    TrainerMessage.WEIGHTS: Dashboard._trainer_weights,
    TrainerMessage.CHECKPOINTS: Dashboard._trainer_checkpoints,
    TrainerMessage.NOTICE: Dashboard._trainer_notice,
    TrainerMessage.CHANGED: Dashboard._trainer_changed,
    TrainerMessage.PROBE: Dashboard._trainer_probe,
    TrainerMessage.ERROR: Dashboard._trainer_error,
}
