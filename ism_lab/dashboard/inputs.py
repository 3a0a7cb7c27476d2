"""What a control sends, made a number: the whole-number check the handlers share (the
finite-number parser is `files.finite_number`; a browser's number field may send 3.0 or "3";
a checkbox's true is not a number here, though float() would take it)."""

from __future__ import annotations

from ism_lab.errors import UserError
from ism_lab.files import finite_number


def number(value) -> float | None:
    """A finite number a control sent, or None; a GUI's true/false is none."""
    return None if isinstance(value, bool) else finite_number(value)


def whole(label: str, value, lo: int, hi: int, *, noun: str = "a whole number", hi_text: str | None = None) -> int:
    """A whole number from lo to hi, or a UserError naming `label`, the range and the value."""
    v = number(value)
    if v is None or v != int(v) or not lo <= v <= hi:
        raise UserError(f"{label} must be {noun} from {lo} to {hi_text or hi}, got {value!r}")
    return int(v)
