"""Phase timings and the wall-clock limit of one solve_sipcc run."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from sipcc_drake.sipcc.result import PhaseTimings


class TimeUp(Exception):
    """The run's time limit passed (raised between phases and inside an MPCC solve, caught by the loop)."""


class PhaseClock:
    """Seconds per phase of the loop (PhaseTimings) and the run's time limit."""

    def __init__(self, limit_s: float) -> None:
        self.start = time.perf_counter()
        self.limit_s = limit_s
        self.timings = PhaseTimings()

    def elapsed(self) -> float:
        """Seconds since the run started."""
        return time.perf_counter() - self.start

    @property
    def deadline(self) -> float:
        """The time.perf_counter() value at which the limit passes (inf: none)."""
        return self.start + self.limit_s

    def check(self) -> None:
        """Raise TimeUp once the limit has passed."""
        if self.elapsed() > self.limit_s:
            raise TimeUp

    def phase(self, name: str) -> _Phase:
        """``with clock.phase("oracle"):`` adds the block's time to that phase."""
        return _Phase(self, name)

    def problem_call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """fn(*args, **kwargs), its time counted as problem evaluation (inside the current phase)."""
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.timings.problem_evaluation += time.perf_counter() - t0


class _Phase:
    def __init__(self, clock: PhaseClock, name: str) -> None:
        self.clock, self.name, self.seconds = clock, name, 0.0

    def __enter__(self) -> _Phase:
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self.t0
        timings = self.clock.timings
        setattr(timings, self.name, getattr(timings, self.name) + self.seconds)
