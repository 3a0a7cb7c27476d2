"""Over the tabs, under the training status: what the scene shows now (training, a
watched policy, the arena, a replay) and the Record button, which records whatever the
scene plays (the live world or the arena) until pressed again."""

from __future__ import annotations

import viser

from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.controls import Controls


class SceneBar:
    def __init__(self, gui: viser.GuiApi, controls: Controls) -> None:
        self.info = gui.add_markdown("")
        self.record = controls.button(
            "Record",
            Cmd.RECORD,
            icon=viser.Icon.PLAYER_RECORD,
            hint="Record what the scene plays, decision by decision, into the runs "
            "folder's recordings/ (press again to stop and save)",
        )

    def show(self, text: str, recording: bool, can_record: bool) -> None:
        if self.info.content != text:
            self.info.content = text
        label = "Stop recording" if recording else "Record"
        if self.record.label != label:
            self.record.label = label
            self.record.icon = viser.Icon.PLAYER_STOP if recording else viser.Icon.PLAYER_RECORD
            self.record.color = "red" if recording else None
        if self.record.visible != can_record:
            self.record.visible = can_record
