"""Where a training step's time goes: a lap clock that collection and the update mark as
they go, read by `ism-lab bench profile`. Training passes no clock (`NO_CLOCK`, whose
marks cost a method call), so the figures cost nothing when nobody asks for them.

    clock = PhaseClock()
    clock.start()
    ...; clock.lap("acting")          the time since the previous mark is "acting"
    fn = clock.timed("world step", fn) a call of fn is booked to "world step", and not to
                                       the lap it happens inside
"""

from __future__ import annotations

import time
from collections import defaultdict


class PhaseClock:
    def __init__(self, timer=time.perf_counter) -> None:
        """`timer`: wall time by default; time.process_time books this process's CPU time
        (on a machine other jobs share, their load then shows less)."""
        self.timer = timer
        self.seconds: dict[str, float] = defaultdict(float)
        self._mark = timer()
        self._inner = 0.0   # seconds of timed() calls since the last mark (not the lap's)

    def start(self) -> None:
        self._mark, self._inner = self.timer(), 0.0

    def lap(self, name: str) -> None:
        now = self.timer()
        self.seconds[name] += now - self._mark - self._inner
        self._mark, self._inner = now, 0.0

    def timed(self, name: str, fn):
        """fn, with the time of each call booked to `name` (exclusive of the lap it is in)."""
        def wrapper(*args, **kwargs):
            t0 = self.timer()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = self.timer() - t0
                self.seconds[name] += dt
                self._inner += dt
        return wrapper


class _NoClock:
    def start(self) -> None:
        pass

    def lap(self, name: str) -> None:
        pass


NO_CLOCK = _NoClock()
