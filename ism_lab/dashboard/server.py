"""The dashboard server: a viser GUI, a live world and the per-mode trainers, tied
together by ONE loop thread.

GUI callbacks (viser runs them concurrently in a thread pool) only put commands on a
queue; the loop applies them in order between frames, so the live world, the state
and the trainers are only ever touched by one thread and need no locks. Each tick it:
applies commands, reads the trainers' messages, advances what the scene shows (the
state's `view`, see views.py: training, a watched policy, the arena or a replay) at
its speed, and sends a scene frame; the ISM panel and the plots refresh at lower rates.

Both are looked up in explicit tables, never by name: a command's handler in
`command_table.COMMANDS`, a trainer message's in `TRAINER_MESSAGES` (end of this file).
"""

from __future__ import annotations

import queue
import threading
import time
import traceback
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np
import viser
from viser import _messages as viser_messages  # pinned viser 1.1.1: see the share tunnel below

from ism_lab.config import MODES, CommConfig, ExperimentConfig, load_experiment, validate_section
from ism_lab.dashboard.actions import Actions
from ism_lab.dashboard.arena_actions import ArenaActions
from ism_lab.dashboard.arena_view import ArenaView
from ism_lab.dashboard.command_table import COMMANDS
from ism_lab.dashboard.commands import Cmd, Command
from ism_lab.dashboard.history import History
from ism_lab.dashboard.ism_panel import IsmPanel
from ism_lab.dashboard.live_world import LiveWorld
from ism_lab.dashboard.network import NetworkActions
from ism_lab.dashboard.panels import Panels
from ism_lab.dashboard.plots import Plots
from ism_lab.dashboard.record_actions import RecordActions
from ism_lab.dashboard.scene import Geometry, SceneView
from ism_lab.dashboard.settings import MODE_LABELS, DashboardConfig
from ism_lab.dashboard.state import LiveState
from ism_lab.dashboard.status import status_markdown
from ism_lab.dashboard.trainer_messages import TrainerMessage
from ism_lab.dashboard.trainers import TrainerPool
from ism_lab.dashboard.views import Views
from ism_lab.dashboard.viser_fixes import install as install_viser_fixes
from ism_lab.dashboard.watch_actions import WatchActions
from ism_lab.errors import UserError
from ism_lab.layouts import load_layout
from ism_lab.theatre import catalog as cat

DECISIONS_PER_S = 10.0  # SPEC section 3: a robot decides every 0.1 s of simulated time
MAX_DECISIONS_PER_TICK = 50  # a slow tick must not snowball into a longer one


class Dashboard(Actions, NetworkActions, WatchActions, ArenaActions, RecordActions, Views):
    def __init__(self, cfg: DashboardConfig, host: str = "127.0.0.1", port: int = 8080,
                 start_trainers: bool = True, watch: list[str | Path] | None = None) -> None:
        """`watch`: run folders and sweep output folders to list and play, read only. With
        any, no trainer starts until the user asks for training (as `start_trainers=False`),
        and the scene opens playing the first policy of the first folder."""
        self.cfg = cfg
        self.state = LiveState(mode=cfg.mode, layout=cfg.layout, team_size=cfg.team_size, seed=cfg.seed,
                               train_all=cfg.train_all_modes, speed=cfg.watch_speed)
        load_layout(cfg.layout)  # refuse a bad layout before anything starts
        self.exp = load_experiment(cfg.resolve(cfg.experiment), overrides={
            "layout": cfg.layout, "world.n_robots": cfg.team_size, "seed": cfg.seed,
            "ppo.max_steps": cfg.target_steps, **({"log.loggers": cfg.loggers} if cfg.loggers is not None else {})})
        self.runs_root = cfg.resolve(cfg.runs_dir)
        # The watched folders: each checked now (one clear message for a bad one, before
        # anything starts), and the dashboard's own runs folder must not lie inside one.
        self.watch_paths = [Path(p).expanduser().resolve() for p in watch or []]
        first_watched = [cat.scan_path(p) for p in self.watch_paths][:1]
        cat.ensure_outside(self.runs_root, self.watch_paths)
        if self.watch_paths:
            start_trainers = False
        self.state.theatre.training_started = start_trainers
        # the experiment's network and occlusion are where the controls start
        self.state.comm = self.exp.comm.model_dump(mode="json")
        self.state.occlusion = self.exp.world.sensing.occlusion
        self.mode_experiments: dict = {}  # a mode trained from a copied run keeps that run's experiment
        # refuse, before anything starts, a mode to show or train that this experiment cannot run
        for mode in dict.fromkeys([cfg.mode, *cfg.start_modes, *(MODES if cfg.train_all_modes else ())]):
            self.mode_experiment(mode)
        self.history = History(MODES)
        self.commands: queue.Queue[Command] = queue.Queue()
        self.live = LiveWorld(self.exp, cfg.layout, cfg.mode, cfg.team_size, cfg.seed)
        # the other views' objects (views.py), made when first asked for
        self.watched: LiveWorld | None = None
        self.arena = None
        self.replay = None
        self.recorder = None  # the live world's recording in progress
        self.capture = None  # the decisions a video is being made of
        self._filming = False  # a video is being drawn and encoded on its own thread
        self._view_before_replay = "training"  # where Close replay goes back to
        self._summary, self._summary_of = [], None  # the arena's summary, and the (arena, rows) it is of
        self.catalog: list = []
        self.catalog_problems: list[str] = []  # the watched folders that could not be read, and why
        self.isms_decision: int | None = None
        self.last_arena_export: Path | None = None
        self.last_video: Path | None = None
        self.geom = Geometry.from_config(self.exp.world, self.exp.ism)
        self.checkpoint_paths: dict[str, dict[str, str]] = {m: {} for m in MODES}
        self.isms: dict[str, np.ndarray] | None = None
        self.errors: list[str] = []  # unexpected exceptions in the loop (shown, logged, survived)
        self.last_export: Path | None = None
        self.notices: list[tuple[str, bool]] = []
        self.last_click: tuple[float, float] | None = None  # floor point of the latest click

        install_viser_fixes()  # a thread race in viser's message buffers, and slow icons (viser_fixes.py)
        self.server = viser.ViserServer(host=host, port=port, label="ISM Lab", verbose=False)
        self.host = host
        self.port = self.server.get_port()  # a busy port silently becomes the next free one
        # No public share tunnel (share.viser.studio): it would publish the controls to
        # anyone, which is what binding to 127.0.0.1 and --allow-remote guard against.
        # The button is hidden (panels.py) and a client's request for one is ignored.
        self.server._websock_server.unregister_handler(viser_messages.ShareUrlRequest)
        self.scene = SceneView(self.server, self.geom)
        self.arena_view = ArenaView(self.server, self.geom)
        self.panels = Panels(self.server, self.submit, self.state)
        with self.panels.ism_tab:
            self.ism_panel = IsmPanel(self.server.gui, self.exp.ism.grid)
        with self.panels.plots_tab:
            self.plots = Plots(self.server.gui, MODES)
        self.panels.place()
        self.server.scene.on_click()(self._on_click)

        self.trainers = TrainerPool(MODES, self._trainer_spec, cfg.trainer_threads or self.exp.ppo.torch_threads)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="ism-lab-dashboard", daemon=True)
        self.ticks = 0
        self._frame_times: list[float] = []
        self._scan()
        self._show_recordings()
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
                    self.play(None, entry.key)
                    return
                except UserError as exc:
                    print(f"ism-lab serve: cannot play {entry.name}: {exc}", flush=True)
        print(f"ism-lab serve: {self.watch_paths[0]} holds no policy that can be played yet", flush=True)
    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}"

    # -- lifecycle --------------------------------------------------------------------------
    def start(self) -> "Dashboard":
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
        self.notices = (self.notices + [(text, error)])[-50:]  # also for tests and describe()
        targets = self.server.get_clients()
        if client is not None:
            cid = client if isinstance(client, int) else client.client_id
            targets = {cid: targets[cid]} if cid in targets else {}
        for c in targets.values():
            try:
                c.add_notification(title or ("Not possible" if error else "ISM Lab"), text,
                                   auto_close_seconds=6.0, color="red" if error else "blue")
            except Exception:  # noqa: BLE001 - a browser that just closed
                pass

    def _apply(self, cmd: Command) -> None:
        COMMANDS[cmd.name](self, cmd.client, **cmd.args)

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

    def _trainer_metrics(self, mode: str, msg: dict) -> None:
        self.history.add_metrics(mode, msg["row"])

    def _trainer_history(self, mode: str, msg: dict) -> None:
        self.history.replace(mode, msg["rows"])

    def _trainer_weights(self, mode: str, msg: dict) -> None:
        self.live.load_weights(mode, msg["spec"], msg["state"], msg["steps"])

    def _trainer_checkpoints(self, mode: str, msg: dict) -> None:
        self.trainers.info[mode].checkpoints = msg["items"]
        if mode == self.state.mode:
            self._show_checkpoints(select=msg.get("saved"))

    def _trainer_notice(self, mode: str, msg: dict) -> None:
        self.notify(msg.get("client"), f"{MODE_LABELS[mode]}: {msg['text']}", error=bool(msg.get("error")))

    def _trainer_probe(self, mode: str, msg: dict) -> None:
        """The server sends no probe; the answer is for a test that asked the trainer."""

    def _trainer_error(self, mode: str, msg: dict) -> None:
        self.trainers.info[mode].error = msg["text"]
        self.errors = (self.errors + [f"trainer {mode}: {msg['text']}"])[-20:]
        print(f"ism-lab serve: trainer {mode} failed: {msg['text']}\n{msg.get('trace', '')}", flush=True)
        self.notify(None, f"{MODE_LABELS[mode]} trainer stopped: {msg['text']}", error=True)

    def _show_checkpoints(self, select: str | None = None) -> None:
        mode = self.state.mode
        paths = self.trainers.info[mode].checkpoints
        labels = {f"{Path(p).parent.parent.name}/{Path(p).stem}": p for p in paths}
        self.checkpoint_paths[mode] = labels
        chosen = next((k for k, v in labels.items() if v == select), None) or (list(labels)[-1] if labels else None)
        self.panels.show_checkpoints(list(labels), chosen)
        self.state.checkpoint = chosen

    # -- the loop ---------------------------------------------------------------------------
    def mode_experiment(self, mode: str) -> ExperimentConfig:
        """The experiment `mode` trains and plays with here: the dashboard's (after "Train
        from here", that run's own) with the live team size, layout, seed, network and
        occlusion. Validated, since a copy with fields changed is not: an experiment that
        cannot run a mode (a CommNet needs two layers) is refused with the reason."""
        base = self.mode_experiments.get(mode, self.exp)
        sensing = base.world.sensing.model_copy(update={"occlusion": self.state.occlusion})
        world = base.world.model_copy(update={"n_robots": self.state.team_size, "sensing": sensing})
        exp = base.model_copy(update={"mode": mode, "layout": self.state.layout, "seed": self.state.seed,
                                      "world": world, "comm": CommConfig(**self.state.comm)})
        return validate_section(ExperimentConfig, exp.model_dump(mode="json"),
                                f"the experiment {MODE_LABELS[mode]} would run with here")

    def _trainer_spec(self, mode: str) -> dict:
        return {"experiment": self.mode_experiment(mode).model_dump(mode="json"), "runs_root": str(self.runs_root),
                "weights_every_s": self.cfg.weights_every_s, "nice": self.cfg.trainer_nice}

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
                speed = self._scene_speed()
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
                self._guarded(self.plots.update, self.history, self.state.mode)
                self._guarded(self._update_status)
                self._guarded(self._update_arena_numbers)
                next_plot = t0 + 1.0 / self.cfg.plot_hz
            self.ticks += 1
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))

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
                f"(Runs tab) goes on with a watched run; runs go to `{self.runs_root}`.")
            self.panels.progress.value = 0.0
            self.panels.run_info.content = "Run folder: (none yet)"
            return
        snap = self.live.snapshot()
        text, progress = status_markdown(
            mode=mode, status=info.status, error=info.error, paused=self.state.paused,
            train_all=self.state.train_all, target=self.cfg.target_steps, scene_rate=self.scene_rate,
            live=(len(snap["robots"]), len(snap["packages"]), len(snap["trash"])),
            others={m: self.trainers.info[m].status.get("steps") for m in MODES if m != mode})
        self.panels.status.content = text
        self.panels.progress.value = progress
        self.panels.run_info.content = f"Run folder: `{info.run_path or '(starting)'}`"

    def describe(self) -> dict:
        """The server's state, for tests and the CLI: plain values only."""
        snap = self.live.snapshot()
        return {"state": asdict(self.state), "live_mode": self.live.mode, "live_robots": len(snap["robots"]),
                "live_packages": snap["packages"].copy(), "live_trash": snap["trash"].copy(),
                "layout_walls": len(snap["walls"]), "scene_frames": self.scene.frames,
                "trainers": {m: dict(i.status) for m, i in self.trainers.info.items()},
                "runs": {m: i.run_path for m, i in self.trainers.info.items()}, "errors": list(self.errors),
                "notices": list(self.notices), "live_comm": self.live.env.comm.model_dump(mode="json"),
                "live_occlusion": self.live.occlusion, "live_hub": self.live.env.hub is not None,
                "view": self.state.view, "catalog": len(self.catalog),
                "watching": None if self.watched is None else self.watched.player.name,
                "watched_robots": None if self.watched is None else self.watched.n_robots,
                "arena": None if self.arena is None else {"labels": self.arena.labels,
                                                          "decisions": self.arena.decisions,
                                                          "episodes": len(self.arena.results())},
                "replay": None if self.replay is None else {"name": self.replay.name,
                                                            "decision": self.replay.cursor.position,
                                                            "length": self.replay.cursor.length},
                "isms_decision": self.isms_decision}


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
    TrainerMessage.PROBE: Dashboard._trainer_probe,
    TrainerMessage.ERROR: Dashboard._trainer_error,
}
