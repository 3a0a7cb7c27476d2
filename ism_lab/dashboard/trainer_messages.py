"""The names spoken between the dashboard and a mode's trainer process, one list for
both ends (`trainer_process.py` on either side of the queues, `trainers.py`, and the
server's table of what it does with each message).

    dashboard --TrainerCommand--> trainer
    dashboard <--TrainerMessage-- trainer

On the queues a name travels as its plain text (the child unpickles nothing of ours).
Whoever puts one on a queue passes it through `trainer_command` / `trainer_message`
first, so a misspelt name raises where it was written instead of being lost on the
other side. Imports nothing but the standard library: the trainer child loads it.
"""

from __future__ import annotations

from enum import Enum


class _Name(str, Enum):
    def __str__(self) -> str:  # its text in messages, as StrEnum (Python 3.11+) would print
        return self.value


class TrainerCommand(_Name):
    """What the dashboard tells a trainer."""

    PAUSE = "pause"
    RESUME = "resume"
    CONFIGURE = "configure"  # team_size, layout, comm, occlusion: the training worlds follow
    NEW_RUN = "new_run"
    SAVE = "save"
    LOAD = "load"
    EVENT = "event"  # a live change, for the run's events.jsonl
    CHANGE = "change"  # an intervention in the training worlds (interventions/changes.py)
    SCHEDULE = "schedule"  # a schedule's text to play from now on
    THREADS = "threads"
    PROBE = "probe"  # which modules the child has loaded (tests: it never loads the GUI)
    STOP = "stop"


class TrainerMessage(_Name):
    """What a trainer tells the dashboard."""

    READY = "ready"
    STATUS = "status"
    METRICS = "metrics"
    WEIGHTS = "weights"
    HISTORY = "history"
    CHECKPOINTS = "checkpoints"
    NOTICE = "notice"
    CHANGED = "changed"  # where an intervention landed (its event), and the setting it changed
    PROBE = "probe"
    ERROR = "error"


class UnknownTrainerName(ValueError):
    """A trainer command or message name that is not in the lists above: a bug."""


def trainer_command(name: TrainerCommand | str) -> TrainerCommand:
    return _parse(TrainerCommand, name, "trainer command")


def trainer_message(name: TrainerMessage | str) -> TrainerMessage:
    return _parse(TrainerMessage, name, "trainer message")


def _parse(names: type[Enum], name, what: str):
    try:
        return names(name)
    except ValueError:
        known = ", ".join(n.value for n in names)
        raise UnknownTrainerName(f"unknown {what} {name!r}; the {what}s are: {known}") from None
