"""A control of the GUI and the command it sends: the rows of `Panels.bindings`, the one
table of which control sends what (every tab builds its own rows; `panels.py` connects
them all the same way)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ism_lab.dashboard.commands import Cmd


@dataclass(frozen=True)
class Binding:
    """One control and the command it sends. `args` turns the control's value into the
    command's arguments; a button has none and sends the command bare. A field made with
    `committed_fields.committed` has its `form`: it sends when the user commits it
    (Enter, or leaving it), not on every keystroke."""

    handle: Any  # a viser GUI handle
    command: Cmd
    args: Callable[[Any], dict] | None = None
    form: Any = None  # the field's viser form, for a committed field

    @property
    def is_button(self) -> bool:
        return self.args is None


def value(convert: Callable = lambda v: v) -> Callable[[Any], dict]:
    """The control's value, converted, as the command's `value` argument."""
    return lambda v: {"value": convert(v)}


def label_of(table: dict, value) -> str:
    """The label a table of (label -> value) shows for `value`."""
    return next(k for k, v in table.items() if v == value)
