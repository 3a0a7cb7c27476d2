"""Over the tabs, under the training status: what the scene shows now (training, a
watched policy, the arena, a replay) and the Record button, which records whatever the
scene plays (the live world or the arena) until pressed again."""

from __future__ import annotations

import viser

from ism_lab.dashboard.bindings import Binding
from ism_lab.dashboard.commands import Cmd


class SceneBar:
    def __init__(self, gui: viser.GuiApi) -> None:
        self.info = gui.add_markdown("")
        self.record = gui.add_button(
            "Record",
            icon=viser.Icon.PLAYER_RECORD,
            hint="Record what the scene plays, decision by decision, into the runs "
            "folder's recordings/ (press again to stop and save)",
        )

    def bindings(self) -> tuple[Binding, ...]:
        return (Binding(self.record, Cmd.RECORD),)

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
