"""Ctrl+C during training, made reliable.

Python turns SIGINT into a KeyboardInterrupt at whatever bytecode runs next, and where
that is a finalizer (`__del__`, a weakref callback) or a callback from C, Python prints
"Exception ignored" and carries on: the Ctrl+C is lost and training runs on. So while
`train` runs in the main thread, the first Ctrl+C only sets a flag, and the training
loop raises KeyboardInterrupt itself at its next check (before and after each rollout,
after each update); a second Ctrl+C raises at once. Anywhere else (a Ray task's thread,
a process that installed its own handler) nothing is changed.
"""

from __future__ import annotations

from typing import Any

import signal
import threading


class CtrlC:
    def __init__(self) -> None:
        self.pressed = False
        self._previous: Any = None  # the handler before ours (a callable, or SIG_DFL / SIG_IGN)

    def install(self) -> "CtrlC":
        if threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def _on_sigint(self, signum, frame) -> None:
        if self.pressed:
            raise KeyboardInterrupt  # the second Ctrl+C: do not wait for the loop
        self.pressed = True

    def check(self) -> None:
        """Raise the Ctrl+C the flag holds, from a point where raising is safe."""
        if self.pressed:
            raise KeyboardInterrupt

    def uninstall(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
