"""The GUI controls, built once. Callbacks only put a command on the dashboard's queue
(they run concurrently in viser's thread pool); the loop thread applies it, validates
it, and writes the resulting state back into the controls with `show_state`. Which
command each control sends is one table, `Panels.bindings`.

A value the loop writes back reaches callbacks with `event.client is None`; those are
ignored, so reflecting state never echoes into a new command.
"""

from __future__ import annotations

from typing import Any, Callable

import viser

from ism_lab.dashboard import network
from ism_lab.dashboard.arena_tab import ArenaTab
from ism_lab.dashboard.bindings import Binding, label_of, value
from ism_lab.dashboard.committed_fields import CommittedFields
from ism_lab.dashboard.replay import ReplayBar
from ism_lab.dashboard.runs_tab import RunsTab
from ism_lab.dashboard.scene_bar import SceneBar
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.viser_fixes import set_value
from ism_lab.dashboard.ism_panel import LAYERS
from ism_lab.dashboard.settings import (
    GUI_MAX_TEAM,
    MAX_VIDEO_DECISIONS,
    MODE_LABELS,
    OVERLAYS,
    TOOLS,
    VIDEO_FORMATS,
    layout_labels,
)
from ism_lab.dashboard.state import LiveState
from ism_lab.errors import UserError
from ism_lab.methods import METHODS

SPEEDS = {"1x (real time)": 1.0, "2x": 2.0, "4x": 4.0, "8x": 8.0, "16x": 16.0}
OVERLAY_LAYERS = LAYERS[1:] + LAYERS[:1]  # the ISM's layers, packages first (what one overlays most)
NO_CHECKPOINT = "(no checkpoint yet)"

Submit = Callable[..., None]  # submit(name, client=None, **args)
# what the scene plays when it is not the training the Train tab's controls set
NOT_TRAINING = {"watching": "a watched policy", "arena": "the arena", "replay": "a replay"}


def train_note(view: str) -> str:
    """The Train tab's first line: empty while the scene shows the training."""
    if view not in NOT_TRAINING:
        return ""
    return (
        f"**The scene plays {NOT_TRAINING[view]}, not this training** (the line over the tabs says "
        "which). These controls set the training; *Back to training* (Runs tab) shows it."
    )


class Panels:
    def __init__(self, server: viser.ViserServer, submit: Submit, state: LiveState) -> None:
        gui = server.gui
        self.gui_main = gui.main_panel
        self._submit = submit
        self.fields = CommittedFields(gui)  # the number and text fields, applied when committed
        gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False)
        gui.set_panel_label("ISM Lab")

        # Always visible above the tabs: what is training and how far it got.
        self.status = gui.add_markdown("Starting...")
        self.progress = gui.add_progress_bar(0.0, animated=False)
        # ...and what the scene shows, with the Record button, and a replay's timeline.
        self.scene_bar = SceneBar(gui)
        self.replay_bar = ReplayBar(gui)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Train", viser.Icon.PLAYER_PLAY):
            # said here too, not only over the tabs: these controls set the training, which
            # is not always what the scene plays
            self.train_note = gui.add_markdown("")
            self.mode = gui.add_dropdown(
                "Mode",
                tuple(MODE_LABELS.values()),
                initial_value=MODE_LABELS[state.mode],
                hint="Each mode has its own policy and run folder",
            )
            self.team, self.team_form = self.fields.add(
                gui.add_number,
                "Team size",
                state.team_size,
                step=1,
                hint=f"1 to {GUI_MAX_TEAM} robots; the current policy continues (Enter or leaving the field "
                "applies it)",
            )
            self.layouts = layout_labels(state.layout)  # name -> label: every layout there is
            self.layout = gui.add_dropdown(
                "Layout", tuple(self.layouts.values()), initial_value=self.layouts[state.layout]
            )
            self.speed = gui.add_dropdown(
                "Watch speed",
                tuple(SPEEDS),
                initial_value=label_of(SPEEDS, state.speed) if state.speed in SPEEDS.values() else "1x (real time)",
            )
            self.pause = gui.add_button("Pause training", icon=viser.Icon.PLAYER_PAUSE)
            self.train_all = gui.add_checkbox(
                "Train all modes",
                state.train_all,
                hint="Off: only the mode on screen trains. On: all modes share the CPU",
            )
            with gui.add_folder("Runs and checkpoints"):
                self.seed, self.seed_form = self.fields.add(
                    gui.add_number, "Seed", state.seed, step=1, hint="Seed of the next new run and the live world"
                )
                self.new_run = gui.add_button("Start new run", hint="A fresh policy and run folder for this mode")
                self.save = gui.add_button("Save checkpoint", icon=viser.Icon.DEVICE_FLOPPY)
                self.ckpt = gui.add_dropdown("Checkpoint", (NO_CHECKPOINT,))
                self.load = gui.add_button("Load checkpoint", icon=viser.Icon.FOLDER_OPEN)
                self.run_info = gui.add_markdown("")
        with tabs.add_tab("World", viser.Icon.CLICK):
            self.tool = gui.add_dropdown("Click tool", tuple(TOOLS), initial_value=label_of(TOOLS, state.tool))
            gui.add_markdown("Click on the floor to use the tool on the live world.")
            self.respawn = gui.add_button("Respawn all items", icon=viser.Icon.REFRESH)
            self.overlay = gui.add_dropdown("Floor overlay", tuple(OVERLAYS), initial_value="Off")
            self.overlay_layer = gui.add_dropdown("Overlay layer", OVERLAY_LAYERS, initial_value="packages")
            self.world_info = gui.add_markdown("")
        with tabs.add_tab("Network", viser.Icon.ANTENNA):
            gui.add_markdown(
                "How ISM-Shared's uploads reach the hub and its matrix comes back, and "
                "CommNet's messages reach the teammates (the other modes use no radio). "
                "Changes act on the live world and every mode's training at once."
            )
            c = state.comm
            self.drop, self.drop_form = self.fields.add(
                gui.add_number,
                "Upload drop",
                c["drop"],
                step=0.05,
                hint="Probability (0 to 1) that a robot's upload to the hub is lost",
            )
            self.delay, self.delay_form = self.fields.add(
                gui.add_number,
                "Upload delay",
                c["delay"],
                step=1,
                hint="Decisions (0.1 s each) an upload takes to reach the hub",
            )
            self.broadcast_drop, self.broadcast_drop_form = self.fields.add(
                gui.add_number,
                "Broadcast drop",
                c["broadcast_drop"],
                step=0.05,
                hint="Probability (0 to 1) that the hub's matrix does not reach a robot (it acts on the last "
                "one it got)",
            )
            self.max_age, self.max_age_form = self.fields.add(
                gui.add_text,
                "Max age",
                network.format_max_age(c["max_age"]),
                hint="Decisions after which the hub forgets an upload; empty: never",
            )
            self.offline, self.offline_form = self.fields.add(
                gui.add_text,
                "Offline robots",
                network.format_offline(c["offline"]),
                hint="Robot numbers 0..N-1, e.g. 1, 3: they upload nothing and get no matrix (or click them "
                "with the World tab's tool)",
            )
            self.perfect = gui.add_button(
                "Perfect network",
                icon=viser.Icon.ANTENNA_BARS_5,
                hint="Back to the paper's ISM-Shared: nothing lost, late or offline",
            )
            self.network_info = gui.add_markdown("")
            self.occlusion = gui.add_checkbox(
                "Walls block the view",
                state.occlusion,
                hint="Occlusion: a robot does not see (nor upload) what a wall hides from it. All modes",
            )
        with tabs.add_tab("Runs", viser.Icon.LIST):
            self.runs = RunsTab(gui, state, self.fields)
        with tabs.add_tab("Arena", viser.Icon.LAYOUT_COLUMNS):
            self.arena = ArenaTab(gui)
        with tabs.add_tab("Export", viser.Icon.DOWNLOAD):
            gui.add_markdown(
                "Writes the run summary (JSON, Markdown tables, metrics CSV, curves PNG) "
                "into the run folder and offers it as a download."
            )
            self.export = gui.add_button("Export run summary", icon=viser.Icon.FILE_EXPORT)
            self.export_info = gui.add_markdown("")
            gui.add_markdown(
                "**Video of the scene**: a replay films its recording; the live world and the "
                "arena are filmed over the next decisions they play. Into the runs folder's "
                "videos/, and downloaded."
            )
            t = state.theatre
            self.video_format = gui.add_dropdown("Video format", tuple(VIDEO_FORMATS), initial_value=t.video_format)
            self.video_decisions, self.video_decisions_form = self.fields.add(
                gui.add_number,
                "Video length (decisions)",
                t.video_decisions,
                step=10,
                hint=f"Decisions to film (10 a second of video), 1 to {MAX_VIDEO_DECISIONS}",
            )
            self.video_ism = gui.add_checkbox("ISM beside each floor", t.video_ism)
            self.export_video = gui.add_button("Export video", icon=viser.Icon.MOVIE)
            self.video_info = gui.add_markdown("")

        # The ISM heatmaps and the plots live in a second, movable panel so they can
        # be watched next to the scene while the controls stay on the right.
        self.analysis = gui.add_panel()
        self.ism_tab = self.analysis.add_tab("ISM", viser.Icon.GRID_DOTS)
        self.plots_tab = self.analysis.add_tab("Plots", viser.Icon.CHART_LINE)
        self._wire()

    def place(self) -> None:
        """Dock the panels (after their content exists, so widths are known)."""
        self.gui_main.dock_right()
        self.analysis.dock_left()
        self.analysis.set_width(400)

    # -- callbacks: enqueue only ---------------------------------------------------------
    def _wire(self) -> None:
        inv_mode = {v: k for k, v in MODE_LABELS.items()}
        inv_layout = {v: k for k, v in self.layouts.items()}

        def comm(key: str) -> Callable[[Any], dict]:
            return lambda v: {key: v}

        self.bindings = (
            (
                Binding(self.mode, Cmd.MODE, value(lambda v: inv_mode[v])),
                Binding(self.team, Cmd.TEAM_SIZE, value(), form=self.team_form),
                Binding(self.layout, Cmd.LAYOUT, value(lambda v: inv_layout.get(v, v))),
                Binding(self.speed, Cmd.SPEED, value(lambda v: SPEEDS[v])),
                Binding(self.seed, Cmd.SEED, value(), form=self.seed_form),
                Binding(self.train_all, Cmd.TRAIN_ALL, value()),
                Binding(self.tool, Cmd.TOOL, value(lambda v: TOOLS[v])),
                Binding(self.overlay, Cmd.OVERLAY, value(lambda v: OVERLAYS[v])),
                Binding(self.overlay_layer, Cmd.OVERLAY_LAYER, value()),
                Binding(self.ckpt, Cmd.SELECT_CHECKPOINT, value()),
                Binding(self.occlusion, Cmd.OCCLUSION, value()),
                Binding(self.drop, Cmd.COMM, comm("drop"), form=self.drop_form),
                Binding(self.delay, Cmd.COMM, comm("delay"), form=self.delay_form),
                Binding(self.broadcast_drop, Cmd.COMM, comm("broadcast_drop"), form=self.broadcast_drop_form),
                Binding(self.max_age, Cmd.COMM, comm("max_age"), form=self.max_age_form),
                Binding(self.offline, Cmd.COMM, comm("offline"), form=self.offline_form),
                Binding(self.pause, Cmd.TOGGLE_PAUSE),
                Binding(self.new_run, Cmd.NEW_RUN),
                Binding(self.save, Cmd.SAVE),
                Binding(self.load, Cmd.LOAD),
                Binding(self.respawn, Cmd.RESPAWN),
                Binding(self.export, Cmd.EXPORT),
                Binding(self.perfect, Cmd.PERFECT_NETWORK),
                Binding(self.video_format, Cmd.VIDEO_FORMAT, value()),
                Binding(self.video_decisions, Cmd.VIDEO_LENGTH, value(), form=self.video_decisions_form),
                Binding(self.video_ism, Cmd.VIDEO_ISM, value()),
                Binding(self.export_video, Cmd.EXPORT_VIDEO),
            )
            + self.scene_bar.bindings()
            + self.replay_bar.bindings()
            + self.runs.bindings()
            + self.arena.bindings()
        )
        for binding in self.bindings:
            self._connect(binding)

    def _connect(self, binding: Binding) -> None:
        if binding.is_button:

            @binding.handle.on_click
            def _(event: viser.GuiEvent) -> None:
                self._submit(binding.command, event.client)

            return
        args = binding.args
        assert args is not None  # not a button (is_button above)
        if binding.form is not None:  # the value as committed (Enter, or leaving the field), whole

            @binding.form.on_submit
            def _(event: viser.GuiEvent) -> None:
                if event.client is not None:
                    self.fields.committed(binding.handle)
                    self._submit(binding.command, event.client, **args(binding.handle.value))

            return

        @binding.handle.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is None:  # the loop reflecting state, not a user
                return
            self._submit(binding.command, event.client, **args(event.target.value))

    # -- the loop writes state back ------------------------------------------------------
    def show_state(self, state: LiveState) -> None:
        """Make every control show the server's state (after a command was applied or
        refused). Assignments of an unchanged value send nothing."""
        set_value(self.mode, MODE_LABELS[state.mode])
        self.train_note.content = train_note(state.view)
        self.fields.show(self.team, state.team_size)
        set_value(self.layout, self.layouts.get(state.layout, state.layout))
        set_value(self.speed, label_of(SPEEDS, state.speed) if state.speed in SPEEDS.values() else self.speed.value)
        self.fields.show(self.seed, state.seed)
        set_value(self.train_all, state.train_all)
        set_value(self.tool, label_of(TOOLS, state.tool))
        set_value(self.overlay, label_of(OVERLAYS, state.overlay))
        set_value(self.overlay_layer, state.overlay_layer)
        self._show_network(state)
        self.runs.show_state(state)
        set_value(self.video_format, state.theatre.video_format)
        self.fields.show(self.video_decisions, state.theatre.video_decisions)
        set_value(self.video_ism, state.theatre.video_ism)
        if not state.theatre.training_started:
            self.pause.label, self.pause.icon = "Start training", viser.Icon.PLAYER_PLAY
        elif state.paused:
            self.pause.label, self.pause.icon = "Resume training", viser.Icon.PLAYER_PLAY
        else:
            self.pause.label, self.pause.icon = "Pause training", viser.Icon.PLAYER_PAUSE

    def _show_network(self, state: LiveState) -> None:
        c = state.comm
        self.fields.show(self.drop, c["drop"])
        self.fields.show(self.delay, c["delay"])
        self.fields.show(self.broadcast_drop, c["broadcast_drop"])
        # A text that already means the state stays as typed ("1,3" for robots 1 and 3)
        for handle, parse, fmt, wanted in (
            (self.max_age, network.max_age, network.format_max_age, c["max_age"]),
            (self.offline, network.offline, network.format_offline, c["offline"]),
        ):
            try:
                same = parse(handle.value) == wanted
            except UserError:
                same = False
            self.fields.show(handle, handle.value if same else fmt(wanted))
        set_value(self.occlusion, state.occlusion)
        note = (
            ""
            if METHODS[state.mode].radio
            else (
                f"\n\nThe mode on screen, {MODE_LABELS[state.mode]}, uses no radio: the network acts on "
                "ISM-Shared's and CommNet's training, and shows in the live world once one of them is on screen."
            )
        )
        self.network_info.content = f"Network: {network.describe_comm(c)}.{note}"

    def show_checkpoints(self, names: list[str], selected: str | None) -> None:
        options = tuple(names) if names else (NO_CHECKPOINT,)
        if tuple(self.ckpt.options) != options:
            self.ckpt.options = options
        set_value(self.ckpt, selected if selected in options else options[-1])
