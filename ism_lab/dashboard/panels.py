"""The GUI's tabs, built once: the order and the words of each tab. Every control is
declared once through `controls.Controls` (made, bound to its command, and shown from
the state); callbacks only put a command on the dashboard's queue, and the loop thread
applies it and writes the state back into the controls with `show_state`. Which command
each control sends is one table, `Panels.bindings`.
"""

from __future__ import annotations

import viser

from ism_lab.dashboard import network
from ism_lab.dashboard.arena_tab import ArenaTab
from ism_lab.dashboard.controls import Binding, Controls, Submit
from ism_lab.dashboard.replay import ReplayBar
from ism_lab.dashboard.runs_tab import RunsTab
from ism_lab.dashboard.scene_bar import SceneBar
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.ism_panel import LAYERS
from ism_lab.dashboard.settings import (
    GUI_MAX_TEAM,
    MAX_VIDEO_DECISIONS,
    MODE_LABELS,
    OVERLAYS,
    TOOL_TARGETS,
    TOOLS,
    VIDEO_FORMATS,
    layout_labels,
)
from ism_lab.dashboard.state import LiveState
from ism_lab.dashboard.viser_fixes import set_value
from ism_lab.methods import METHODS

SPEEDS = {"1x (real time)": 1.0, "2x": 2.0, "4x": 4.0, "8x": 8.0, "16x": 16.0}
OVERLAY_LAYERS = LAYERS[1:] + LAYERS[:1]  # the ISM's layers, packages first (what one overlays most)
NO_CHECKPOINT = "(no checkpoint yet)"


def train_note(instead: str | None) -> str:
    """The Train tab's first line: what the scene plays `instead` of the training the
    tab's controls set (`View.instead`); empty while the scene shows the training."""
    if instead is None:
        return ""
    return (
        f"**The scene plays {instead}, not this training** (the line over the tabs says "
        "which). These controls set the training; *Back to training* (Runs tab) shows it."
    )


class Panels:
    def __init__(self, server: viser.ViserServer, submit: Submit, state: LiveState) -> None:
        gui = server.gui
        self.gui_main = gui.main_panel
        c = self.controls = Controls(gui, submit, state)
        gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False)
        gui.set_panel_label("ISM Lab")

        # Always visible above the tabs: what is training and how far it got.
        self.status = gui.add_markdown("Starting...")
        self.progress = gui.add_progress_bar(0.0, animated=False)
        # ...and what the scene shows, with the Record button, and a replay's timeline.
        self.scene_bar = SceneBar(gui, c)
        self.replay_bar = ReplayBar(gui, c)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Train", viser.Icon.PLAYER_PLAY):
            # said here too, not only over the tabs: these controls set the training, which
            # is not always what the scene plays
            self.train_note = gui.add_markdown("")
            self.mode = c.dropdown(
                "Mode",
                {label: mode for mode, label in MODE_LABELS.items()},
                Cmd.MODE,
                shows=lambda s: s.mode,
                hint="Each mode has its own policy and run folder",
            )
            self.team = c.number(
                "Team size",
                Cmd.TEAM_SIZE,
                shows=lambda s: s.team_size,
                step=1,
                hint=f"1 to {GUI_MAX_TEAM} robots; the current policy continues (Enter or leaving the field "
                "applies it)",
            )
            self.layouts = layout_labels(state.layout)  # name -> label: every layout there is
            self.layout = c.dropdown(
                "Layout", {label: name for name, label in self.layouts.items()}, Cmd.LAYOUT, shows=lambda s: s.layout
            )
            self.speed = c.dropdown("Watch speed", SPEEDS, Cmd.SPEED, shows=lambda s: s.speed)
            self.pause = c.button("Pause training", Cmd.TOGGLE_PAUSE, icon=viser.Icon.PLAYER_PAUSE)
            self.train_all = c.checkbox(
                "Train all modes",
                Cmd.TRAIN_ALL,
                shows=lambda s: s.train_all,
                hint="Off: only the mode on screen trains. On: all modes share the CPU",
            )
            with gui.add_folder("Runs and checkpoints"):
                self.seed = c.number(
                    "Seed", Cmd.SEED, shows=lambda s: s.seed, step=1, hint="Seed of the next new run and the live world"
                )
                self.new_run = c.button(
                    "Start new run", Cmd.NEW_RUN, hint="A fresh policy and run folder for this mode"
                )
                self.save = c.button("Save checkpoint", Cmd.SAVE, icon=viser.Icon.DEVICE_FLOPPY)
                self.ckpt = c.dropdown("Checkpoint", (NO_CHECKPOINT,), Cmd.SELECT_CHECKPOINT)  # show_checkpoints
                self.load = c.button("Load checkpoint", Cmd.LOAD, icon=viser.Icon.FOLDER_OPEN)
                self.run_info = gui.add_markdown("")
        with tabs.add_tab("World", viser.Icon.CLICK):
            self.tool = c.dropdown("Click tool", TOOLS, Cmd.TOOL, shows=lambda s: s.tool)
            self.tool_target = c.dropdown(
                "Tools act on",
                TOOL_TARGETS,
                Cmd.TOOL_TARGET,
                shows=lambda s: s.tool_target,
                hint="The live world on screen, the training worlds of the mode on screen "
                "(every world of its batch, before its next rollout), or both",
            )
            gui.add_markdown(
                "Click on the floor to use the tool. In the training worlds a placement lands at "
                "the same spot in every world (skipped where a robot stands); a robot placed or "
                "removed changes every mode's team."
            )
            self.respawn = c.button("Respawn all items", Cmd.RESPAWN, icon=viser.Icon.REFRESH)
            with gui.add_folder("Schedule"):
                self.schedule_file = c.text(
                    "Schedule file",
                    Cmd.SCHEDULE_FILE,
                    shows=lambda s: s.schedule_file,
                    parse=lambda v: v.strip() or None,
                    fmt=lambda v: v or "",
                    hint="A schedule (YAML, docs/COMMAND_LINE.md): its steps count from when it is played",
                )
                self.play_schedule = c.button("Play schedule", Cmd.PLAY_SCHEDULE, icon=viser.Icon.PLAYER_PLAY)
            self.overlay = c.dropdown("Floor overlay", OVERLAYS, Cmd.OVERLAY, shows=lambda s: s.overlay)
            self.overlay_layer = c.dropdown(
                "Overlay layer", OVERLAY_LAYERS, Cmd.OVERLAY_LAYER, shows=lambda s: s.overlay_layer
            )
            self.world_info = gui.add_markdown("")
        with tabs.add_tab("Network", viser.Icon.ANTENNA):
            gui.add_markdown(
                "How ISM-Shared's uploads reach the hub and its matrix comes back, and "
                "CommNet's messages reach the teammates (the other modes use no radio). "
                "Changes act on the live world and every mode's training at once."
            )

            def comm(key: str) -> dict:  # what the field shows, and the command it sends
                return {"shows": lambda s: s.comm[key], "send": lambda v: {key: v}}

            self.drop = c.number(
                "Upload drop",
                Cmd.COMM,
                **comm("drop"),
                step=0.05,
                hint="Probability (0 to 1) that a robot's upload to the hub is lost",
            )
            self.delay = c.number(
                "Upload delay",
                Cmd.COMM,
                **comm("delay"),
                step=1,
                hint="Decisions (0.1 s each) an upload takes to reach the hub",
            )
            self.broadcast_drop = c.number(
                "Broadcast drop",
                Cmd.COMM,
                **comm("broadcast_drop"),
                step=0.05,
                hint="Probability (0 to 1) that the hub's matrix does not reach a robot (it acts on the last "
                "one it got)",
            )
            self.max_age = c.text(
                "Max age",
                Cmd.COMM,
                **comm("max_age"),
                parse=network.max_age,
                fmt=network.format_max_age,
                hint="Decisions after which the hub forgets an upload; empty: never",
            )
            self.offline = c.text(
                "Offline robots",
                Cmd.COMM,
                **comm("offline"),
                parse=network.offline,
                fmt=network.format_offline,
                hint="Robot numbers 0..N-1, e.g. 1, 3: they upload nothing and get no matrix (or click them "
                "with the World tab's tool)",
            )
            self.perfect = c.button(
                "Perfect network",
                Cmd.PERFECT_NETWORK,
                icon=viser.Icon.ANTENNA_BARS_5,
                hint="Back to the paper's ISM-Shared: nothing lost, late or offline",
            )
            self.network_info = gui.add_markdown("")
            self.occlusion = c.checkbox(
                "Walls block the view",
                Cmd.OCCLUSION,
                shows=lambda s: s.occlusion,
                hint="Occlusion: a robot does not see (nor upload) what a wall hides from it. All modes",
            )
        with tabs.add_tab("Runs", viser.Icon.LIST):
            self.runs = RunsTab(gui, c)
        with tabs.add_tab("Arena", viser.Icon.LAYOUT_COLUMNS):
            self.arena = ArenaTab(gui, c)
        with tabs.add_tab("Export", viser.Icon.DOWNLOAD):
            gui.add_markdown(
                "Writes the run summary (JSON, Markdown tables, metrics CSV, curves PNG) "
                "into the run folder and offers it as a download."
            )
            self.export = c.button("Export run summary", Cmd.EXPORT, icon=viser.Icon.FILE_EXPORT)
            self.export_info = gui.add_markdown("")
            gui.add_markdown(
                "**Video of the scene**: a replay films its recording; the live world and the "
                "arena are filmed over the next decisions they play. Into the runs folder's "
                "videos/, and downloaded."
            )
            self.video_format = c.dropdown(
                "Video format", tuple(VIDEO_FORMATS), Cmd.VIDEO_FORMAT, shows=lambda s: s.theatre.video_format
            )
            self.video_decisions = c.number(
                "Video length (decisions)",
                Cmd.VIDEO_LENGTH,
                shows=lambda s: s.theatre.video_decisions,
                step=10,
                hint=f"Decisions to film (10 a second of video), 1 to {MAX_VIDEO_DECISIONS}",
            )
            self.video_ism = c.checkbox("ISM beside each floor", Cmd.VIDEO_ISM, shows=lambda s: s.theatre.video_ism)
            self.export_video = c.button("Export video", Cmd.EXPORT_VIDEO, icon=viser.Icon.MOVIE)
            self.video_info = gui.add_markdown("")

        # The ISM heatmaps and the plots live in a second, movable panel so they can
        # be watched next to the scene while the controls stay on the right.
        self.analysis = gui.add_panel()
        self.ism_tab = self.analysis.add_tab("ISM", viser.Icon.GRID_DOTS)
        self.plots_tab = self.analysis.add_tab("Plots", viser.Icon.CHART_LINE)

    @property
    def bindings(self) -> list[Binding]:
        """Every control and the command it sends: the one table of them."""
        return self.controls.bindings

    def place(self) -> None:
        """Dock the panels (after their content exists, so widths are known)."""
        self.gui_main.dock_right()
        self.analysis.dock_left()
        self.analysis.set_width(400)

    # -- the loop writes state back ------------------------------------------------------
    def show_state(self, state: LiveState) -> None:
        """Make every control show the server's state (after a command was applied or
        refused). Assignments of an unchanged value send nothing."""
        self.controls.show(state)
        if not state.theatre.training_started:
            self.pause.label, self.pause.icon = "Start training", viser.Icon.PLAYER_PLAY
        elif state.paused:
            self.pause.label, self.pause.icon = "Resume training", viser.Icon.PLAYER_PLAY
        else:
            self.pause.label, self.pause.icon = "Pause training", viser.Icon.PLAYER_PAUSE
        note = (
            ""
            if METHODS[state.mode].radio
            else (
                f"\n\nThe mode on screen, {MODE_LABELS[state.mode]}, uses no radio: the network acts on "
                "ISM-Shared's and CommNet's training, and shows in the live world once one of them is on screen."
            )
        )
        self.network_info.content = f"Network: {network.describe_comm(state.comm)}.{note}"

    def show_checkpoints(self, names: list[str], selected: str | None) -> None:
        options = tuple(names) if names else (NO_CHECKPOINT,)
        if tuple(self.ckpt.options) != options:
            self.ckpt.options = options
        set_value(self.ckpt, selected if selected in options else options[-1])
