"""The trainer's messages are one list shared by both ends: every message a trainer
sends has its entry in the server, and a misspelt command or message is refused where
it is written (a bug in our code fails here, not in a user's browser)."""

from __future__ import annotations

import pytest

from ism_lab.dashboard.server import TRAINER_MESSAGES
from ism_lab.dashboard.trainer_messages import (TrainerCommand, TrainerMessage, UnknownTrainerName, trainer_command,
                                                trainer_message)


def test_every_trainer_message_has_its_entry_in_the_server():
    assert set(TRAINER_MESSAGES) == set(TrainerMessage)


def test_a_misspelt_trainer_command_or_message_is_refused():
    with pytest.raises(UnknownTrainerName, match="unknown trainer command 'pasue'.*resume"):
        trainer_command("pasue")
    with pytest.raises(UnknownTrainerName, match="unknown trainer message 'statsu'.*status"):
        trainer_message("statsu")
    # What goes on the queues is the plain text: the other end compares it with the name.
    assert trainer_command("pause") is TrainerCommand.PAUSE and TrainerCommand.PAUSE.value == "pause"
    assert trainer_message(TrainerMessage.STATUS) is TrainerMessage.STATUS and "status" == TrainerMessage.STATUS
