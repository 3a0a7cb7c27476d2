"""Ctrl+C (and SIGTERM) during training, made reliable.

Python turns SIGINT into a KeyboardInterrupt at whatever bytecode runs next, and where
that is a finalizer (`__del__`, a weakref callback) or a callback from C, Python prints
"Exception ignored" and carries on: the Ctrl+C is lost and training runs on. So while
`train` runs in the main thread, the first Ctrl+C only sets a flag, and the training
loop raises KeyboardInterrupt itself at its next check (before and after each rollout,
after each update); a second Ctrl+C raises at once. SIGTERM (a `kill`, a scheduler or a
container stopping the job) is taken the same way, where nobody else handles it, so it
too ends with a checkpoint instead of losing the work since the last periodic one.
Anywhere else (a Ray task's thread, a process that installed its own handler) nothing
is changed.
"""

from __future__ import annotations


import signal
import threading

# signal -> the disposition under which we take it over (anything else: someone else's)
TAKEN = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}


class CtrlC:
    def __init__(self) -> None:
        self.pressed = False
        self.signal_name: str | None = None  # "SIGINT" or "SIGTERM": what stopped training
        self._previous: dict = {}

    def install(self) -> "CtrlC":
        if threading.current_thread() is threading.main_thread():
            for sig, default in TAKEN.items():
                if signal.getsignal(sig) is default:
                    self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, frame) -> None:
        if self.pressed:
            raise KeyboardInterrupt  # the second one: do not wait for the loop
        self.pressed = True
        self.signal_name = signal.Signals(signum).name

    def check(self) -> None:
        """Raise the Ctrl+C the flag holds, from a point where raising is safe."""
        if self.pressed:
            raise KeyboardInterrupt

    def uninstall(self) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
        self._previous = {}
