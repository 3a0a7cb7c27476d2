"""Three fixes to viser 1.1.1 (pinned), installed before the server starts.

1. A thread race.

viser queues every GUI and scene update from the caller's thread (for us, the dashboard
loop) and then calls `asyncio.Event.set()` on its message buffer from that same thread.
`Event.set` walks the event's list of waiting coroutines while viser's event loop, in
its own thread, may be adding or removing one (a browser connecting, or a send loop
going back to sleep). Then our thread gets "RuntimeError: deque mutated during
iteration". The update itself was already queued, but the rest of that frame is cut
short, and the server logs an error. A 30-minute `ism-lab soak` hit it twice.

The fix: the buffers' message events only touch their waiters on the event loop. Called
from another thread, `set()` raises the flag at once (viser reads it synchronously) and
asks the loop to wake the waiters. viser also asks the loop to `set()` after each
update; that call finds the flag raised, so the wake-up must come from here.

2. Icons read once. viser reads each button's icon by opening its zip of some 5,000
icons anew, and reading that zip's directory takes about 30 ms: 0.7 s of every
dashboard's start went on its 25 icons. The zip is now opened once per process.

3. What the page lacks (`page_scripts.py`): number and text fields committed when the
user leaves them (`committed_fields.py`), a click on a Runs table row picking it, and the
replay's timeline scrolled into view when it opens.

4. A typing gap: viser 1.1.1 defines the `value` setter of its input handles two methods
after the getter, so mypy reads `value` as read-only. `set_value` assigns it, typed, in one
place.
"""

from __future__ import annotations

import asyncio
import functools
import threading
import warnings
import zipfile
from typing import TYPE_CHECKING, TypeVar

from ism_lab.dashboard import page_scripts

if TYPE_CHECKING:
    from viser._gui_handles import _GuiInputHandle

T = TypeVar("T")


def set_value(handle: _GuiInputHandle[T], value: T) -> None:
    """`handle.value = value` (the GUI shows it; an unchanged value sends nothing)."""
    handle.value = value  # type: ignore[misc]  # viser 1.1.1's setter is not next to its getter: mypy sees no setter


class LoopSafeEvent(asyncio.Event):
    """An asyncio.Event whose `set()` may be called from any thread."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._home = loop

    def set(self) -> None:
        try:
            on_loop = asyncio.get_running_loop() is self._home
        except RuntimeError:  # no loop runs in this thread
            on_loop = False
        if on_loop:
            super().set()
            return
        self._value = True
        try:
            self._home.call_soon_threadsafe(self._wake)
        except RuntimeError:  # the loop is closed (server stopping): nobody to wake
            pass

    def _wake(self) -> None:
        """On the loop: wake whoever waits now, whatever the flag says by then (another
        send loop may have cleared it; a needless wake-up only makes a loop look again)."""
        for fut in self._waiters:
            if not fut.done():
                fut.set_result(True)


_installed = False


def install() -> None:
    """Give every viser message buffer a LoopSafeEvent, and read icons from one open
    zip (idempotent)."""
    global _installed
    if _installed:
        return
    _read_icons_once()
    page_scripts.install()
    from viser.infra import _async_message_buffer as amb

    buffer_cls = getattr(amb, "AsyncMessageBuffer", None)
    if buffer_cls is None or "message_event" not in getattr(buffer_cls, "__dataclass_fields__", {}):
        warnings.warn("viser's message buffer changed; ism_lab.dashboard.viser_fixes is not installed", stacklevel=2)
        return
    original_init = buffer_cls.__init__

    def __init__(self, *args, **kwargs) -> None:
        original_init(self, *args, **kwargs)
        self.message_event = LoopSafeEvent(self.event_loop)

    buffer_cls.__init__ = __init__
    _installed = True


def _read_icons_once() -> None:
    """viser's `svg_from_icon`, with the icons' zip opened at the first icon and kept open
    (the same text; a lock, since GUI calls may come from several threads)."""
    from viser import _gui_api, _gui_handles, _icons

    modules = (_icons, _gui_api, _gui_handles)
    if not all(hasattr(m, "svg_from_icon") for m in modules) or not hasattr(_icons, "ICONS_DIR"):
        warnings.warn("viser's icons changed; they are read as viser reads them", stacklevel=3)
        return
    lock = threading.Lock()
    opened: list[zipfile.ZipFile] = []

    @functools.cache
    def svg_from_icon(icon_name: str) -> str:
        with lock:
            if not opened:
                opened.append(zipfile.ZipFile(_icons.ICONS_DIR / "tabler-icons.zip"))
            return opened[0].read(f"{icon_name}.svg").decode("utf-8")

    for module in modules:
        module.svg_from_icon = svg_from_icon  # type: ignore[attr-defined]  # a patch of viser's modules, on purpose
