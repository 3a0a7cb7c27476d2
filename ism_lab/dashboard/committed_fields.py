"""Number and text fields that act once, when the user commits them: Enter, or leaving
the field (Tab, a click elsewhere).

viser 1.1.1 sends a field's value on every keystroke (`on_update`): typing 12 into Team
size sent 1, then 12, and the dashboard made a team of 1 on the way (and wrote both into
events.jsonl); Mantine's number input, given a min and a max, also clamps a value when
the field is left and sends the clamped one, so 20 robots became 16 without a word.

viser's forms have the commit this needs: a `<form>` whose submit (Enter in one of its
inputs) reaches the server as `on_submit`, after the keystrokes' updates, so the form's
handle holds the whole value by then. Each committed field is a form of its own
(`CommittedFields.add`), and a script on the page (`page_scripts.LEAVE_COMMITS`) submits
a form whose field the user leaves after changing it. The fields get no min or max in
the browser, so nothing is clamped there: the dashboard checks the value it receives and
refuses a bad one with a notification, as it refuses any bad input.
"""

from __future__ import annotations

from typing import Any, Callable


class CommittedFields:
    """The dashboard's committed fields: made with `add`, shown with `show`.

    Connect a field's form's `on_submit`, not the field's `on_update`
    (`Binding(..., form=form)`), and call `committed(field)` there before the command
    is queued. While a user types, the server's handle holds the
    draft; the loop's `show_state` after any command would put the state back over it,
    so `show` writes a field only when the state it shows changed, or when the field was
    just committed (a refused value goes back to the state)."""

    def __init__(self, gui) -> None:
        self._gui = gui
        self._shown: dict[int, Any] = {}
        self._committed: set[int] = set()

    def add(self, add: Callable[..., Any], *args, **kwargs) -> tuple[Any, Any]:
        """(field, form): `add(*args, **kwargs)` (gui.add_number, gui.add_text) inside a
        form of its own, without a label, so the field looks as it did."""
        with self._gui.add_form(None) as form:
            field = add(*args, **kwargs)
        self._shown[id(field)] = field.value
        return field, form

    def committed(self, field) -> None:
        """The user committed `field` (called before its command is queued): the next
        `show` writes it whatever it holds, so a refused value goes back."""
        self._committed.add(id(field))

    def shown(self, field):
        """What the field last showed of the state (not a draft being typed)."""
        return self._shown.get(id(field), field.value)

    def show(self, field, value) -> None:
        key = id(field)
        if key in self._committed or self._shown.get(key) != value:
            self._committed.discard(key)
            self._shown[key] = value
            field.value = value
