"""The replay's timeline (over the tabs while a recording is on screen): a slider of its
decisions, play / pause, speed, one decision back or on, and close; and `ReplayCursor`,
where on the timeline the replay is, which the loop moves while it plays.

The recording itself (`theatre.recording.Recording`) holds the worlds; nothing is
simulated during a replay, so any decision can be shown at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import viser

from ism_lab.dashboard.controls import Controls, label_of, value
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.viser_fixes import set_value

REPLAY_SPEEDS = {"0.25x": 0.25, "0.5x": 0.5, "1x (real time)": 1.0, "2x": 2.0, "4x": 4.0, "8x": 8.0, "16x": 16.0}


@dataclass
class ReplayCursor:
    """Position on a timeline of `length` frames (frame i: the world after i decisions
    of the recording); `owed` carries fractions of a decision between ticks."""

    length: int
    position: int = 0
    owed: float = 0.0

    @property
    def last(self) -> int:
        return self.length - 1

    def seek(self, i: int) -> int:
        self.position = max(0, min(int(i), self.last))
        self.owed = 0.0
        return self.position

    def advance(self, decisions: float) -> bool:
        """Move on by `decisions` (fractions add up); False once the end is reached."""
        self.owed += decisions
        whole = int(self.owed)
        self.owed -= whole
        self.position = min(self.position + whole, self.last)
        return self.position < self.last


class ReplayBar:
    """The timeline's controls, hidden unless a replay is on screen."""

    def __init__(self, gui: viser.GuiApi, c: Controls) -> None:
        self.folder = gui.add_folder("Replay", visible=False)
        with self.folder:
            self.info = gui.add_markdown("")
            self.slider = c.slider(
                "Decision",
                Cmd.REPLAY_SEEK,
                send=value(int),
                min=0,
                max=1,
                step=1,
                initial_value=0,
                hint="Drag to any decision of the recording",
            )
            self.play = c.button("Pause replay", Cmd.REPLAY_PLAY, icon=viser.Icon.PLAYER_PAUSE)
            self.back = c.button(
                "Step back", Cmd.REPLAY_BACK, icon=viser.Icon.PLAYER_SKIP_BACK, hint="One decision back"
            )
            self.forward = c.button(
                "Step forward", Cmd.REPLAY_FORWARD, icon=viser.Icon.PLAYER_SKIP_FORWARD, hint="One decision on"
            )
            # shown by `show`, from the replay (not from the dashboard's state)
            self.speed = c.dropdown("Replay speed", REPLAY_SPEEDS, Cmd.REPLAY_SPEED, initial_value="1x (real time)")
            self.close = c.button("Close replay", Cmd.REPLAY_CLOSE, icon=viser.Icon.X)
        self._pushed: int | None = None  # the decision the loop last put into the slider

    def moved_by_user(self, position: int) -> None:
        """The slider was dragged there: nothing to write back. (Writing the cursor back
        while later drags are still on their way would pull the slider back under the
        user's hand.)"""
        self._pushed = position

    def show(
        self,
        visible: bool,
        *,
        length: int = 1,
        position: int = 0,
        playing: bool = False,
        speed: float = 1.0,
        info: str = "",
    ) -> None:
        if self.folder.visible != visible:
            self.folder.visible = visible
        if not visible:
            self._pushed = None  # the next replay's first decision is written whatever it is
            return
        top = max(1, length - 1)
        if self.slider.max != top:
            self.slider.max = top
        if position != self._pushed:  # moved by playing or a step button, not by a drag
            set_value(self.slider, position)
            self._pushed = position
        label = "Pause replay" if playing else "Play replay"
        if self.play.label != label:
            self.play.label = label
            self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY
        if speed in REPLAY_SPEEDS.values():
            set_value(self.speed, label_of(REPLAY_SPEEDS, speed))
        if self.info.content != info:
            self.info.content = info
