"""Each GUI control declared once. One call (`Controls.dropdown`, `.number`, ...) makes the
control, connects it to the command it sends and says what of the dashboard's state it
shows; `Controls.show(state)` then writes every control back after the loop applied a
command. Before, each control was written three times (made, bound, shown) and the three
lists had to be kept in step by hand.

Callbacks only put a command on the dashboard's queue (they run concurrently in viser's
thread pool). A value the loop writes back reaches callbacks with `event.client is None`;
those are ignored, so reflecting state never echoes into a new command.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import viser

from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.committed_fields import CommittedFields
from ism_lab.dashboard.state import LiveState
from ism_lab.dashboard.viser_fixes import set_value
from ism_lab.errors import UserError

Submit = Callable[..., None]  # submit(name, client=None, **args)
Shows = Callable[[LiveState], Any]  # the part of the state a control shows


@dataclass(frozen=True)
class Binding:
    """One control and the command it sends. `args` turns the control's value into the
    command's arguments; a button has none and sends the command bare. A committed field
    (`committed_fields.py`) has its `form`: it sends when the user commits it (Enter, or
    leaving it), not on every keystroke. `show` writes the state into the control (None:
    its owner shows it, as the replay's slider or the lists of checkpoints)."""

    handle: Any  # a viser GUI handle
    command: Cmd
    args: Callable[[Any], dict] | None = None
    form: Any = None  # the field's viser form, for a committed field
    show: Callable[[LiveState], None] | None = None

    @property
    def is_button(self) -> bool:
        return self.args is None


def value(convert: Callable = lambda v: v) -> Callable[[Any], dict]:
    """The control's value, converted, as the command's `value` argument."""
    return lambda v: {"value": convert(v)}


def label_of(table: dict, value) -> str:
    """The label a table of (label -> value) shows for `value`."""
    return next(k for k, v in table.items() if v == value)


class Controls:
    """Makes the dashboard's controls and keeps the one table of them (`bindings`).

    A dropdown takes `choices`, a table of label -> value (or a tuple of labels that are
    their own values): it shows labels and sends values. A control's `shows` reads the
    state; a value it has no label for (a dropdown) or None (a field) leaves the control
    as it is."""

    def __init__(self, gui: viser.GuiApi, submit: Submit, state: LiveState) -> None:
        self.gui = gui
        self._submit = submit
        self.start = state  # the state at start: each control's first value
        self.fields = CommittedFields(gui)  # the number and text fields, applied when committed
        self.bindings: list[Binding] = []

    # -- the kinds of control --------------------------------------------------------------
    def button(self, label: str, command: Cmd, **kwargs) -> viser.GuiButtonHandle:
        handle = self.gui.add_button(label, **kwargs)
        return self._bind(Binding(handle, command))

    def dropdown(
        self,
        label: str,
        choices: dict[str, Any] | tuple[str, ...],
        command: Cmd,
        *,
        shows: Shows | None = None,
        send: Callable[[Any], dict] | None = None,
        **kwargs,
    ) -> Any:
        table = choices if isinstance(choices, dict) else {c: c for c in choices}
        if shows is not None and "initial_value" not in kwargs:
            first = shows(self.start)
            kwargs["initial_value"] = label_of(table, first) if first in table.values() else next(iter(table))
        handle = self.gui.add_dropdown(label, tuple(table), **kwargs)

        def show(state: LiveState) -> None:
            assert shows is not None
            wanted = shows(state)
            if wanted in table.values():
                set_value(handle, label_of(table, wanted))

        args = send or value(lambda v: table.get(v, v))
        return self._bind(Binding(handle, command, args, show=show if shows is not None else None))

    def checkbox(self, label: str, command: Cmd, *, shows: Shows, **kwargs) -> viser.GuiCheckboxHandle:
        handle = self.gui.add_checkbox(label, shows(self.start), **kwargs)
        return self._bind(Binding(handle, command, value(), show=lambda state: set_value(handle, shows(state))))

    def slider(self, label: str, command: Cmd, *, send: Callable[[Any], dict], **kwargs) -> Any:
        """Shown by its owner (the replay's timeline moves with the replay, not the state)."""
        return self._bind(Binding(self.gui.add_slider(label, **kwargs), command, send))

    def number(
        self,
        label: str,
        command: Cmd,
        *,
        shows: Shows,
        initial: float | None = None,
        send: Callable[[Any], dict] | None = None,
        **kwargs,
    ) -> viser.GuiNumberHandle:
        """A committed number field, first showing `initial` where the state has no value
        yet. No min or max: the browser would clamp a value silently; the dashboard
        refuses a bad one with a notification instead."""
        first = shows(self.start)
        first = initial if first is None else first
        handle, form = self.fields.add(self.gui.add_number, label, first, **kwargs)

        def show(state: LiveState) -> None:
            wanted = shows(state)
            self.fields.show(handle, self.fields.shown(handle) if wanted is None else wanted)

        return self._bind(Binding(handle, command, send or value(), form=form, show=show))

    def text(
        self,
        label: str,
        command: Cmd,
        *,
        shows: Shows,
        parse: Callable[[str], Any],
        fmt: Callable[[Any], str],
        send: Callable[[Any], dict] | None = None,
        **kwargs,
    ) -> viser.GuiTextHandle:
        """A committed text field for a value written as text (`fmt`, read back with
        `parse`). A text that already means the state stays as typed ("1,3" for robots
        1 and 3, not rewritten to "1, 3")."""
        handle, form = self.fields.add(self.gui.add_text, label, fmt(shows(self.start)), **kwargs)

        def show(state: LiveState) -> None:
            wanted = shows(state)
            try:
                same = parse(handle.value) == wanted
            except UserError:
                same = False
            self.fields.show(handle, handle.value if same else fmt(wanted))

        return self._bind(Binding(handle, command, send or value(), form=form, show=show))

    # -- the loop writes state back ---------------------------------------------------------
    def show(self, state: LiveState) -> None:
        """Make every control show the server's state (after a command was applied or
        refused). Assignments of an unchanged value send nothing."""
        for binding in self.bindings:
            if binding.show is not None:
                binding.show(state)

    # -- callbacks: enqueue only ------------------------------------------------------------
    def _bind(self, binding: Binding):
        self.bindings.append(binding)
        submit = self._submit
        if binding.is_button:

            @binding.handle.on_click
            def _(event: viser.GuiEvent) -> None:
                submit(binding.command, event.client)

            return binding.handle
        args = binding.args
        assert args is not None  # not a button (is_button above)
        if binding.form is not None:  # the value as committed (Enter, or leaving the field), whole

            @binding.form.on_submit
            def _(event: viser.GuiEvent) -> None:
                if event.client is not None:
                    self.fields.committed(binding.handle)
                    submit(binding.command, event.client, **args(binding.handle.value))

            return binding.handle

        @binding.handle.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is None:  # the loop reflecting state, not a user
                return
            submit(binding.command, event.client, **args(event.target.value))

        return binding.handle
