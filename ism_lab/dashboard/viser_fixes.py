"""A fix for a thread race in viser 1.1.1 (pinned), installed before the server starts.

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
"""

from __future__ import annotations

import asyncio
import warnings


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
    """Give every viser message buffer a LoopSafeEvent (idempotent)."""
    global _installed
    if _installed:
        return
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
