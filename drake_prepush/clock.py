"""A planner's wall-clock budget and its progress lines, shared by the NLP search (`nlp.search`) and
branch-and-bound (`minlp.branch_and_bound`): the program is never silent past a few seconds, and every
method's `--budget` means the same (wall-clock seconds, checked between solves, best result kept).

Every budget is read from `now()`: wall-clock seconds, or, inside `with cpu_budgets():`, this process's CPU
seconds (the benchmarks' protocol: on a shared machine a wall-clock budget runs out after less work).
"""

from __future__ import annotations

import contextlib
import math
import time

_timer = time.perf_counter


def now() -> float:
    """Seconds on the budgets' clock (wall clock, or process CPU time inside `cpu_budgets`)."""
    return _timer()


@contextlib.contextmanager
def cpu_budgets():
    """Inside: every planner's budget counts this process's CPU seconds instead of wall-clock seconds."""
    global _timer
    before, _timer = _timer, time.process_time
    try:
        yield
    finally:
        _timer = before

PROGRESS_AFTER_S = 2.0   # s: the first progress line, then one about every PROGRESS_EVERY_S
PROGRESS_EVERY_S = 2.0


class Clock:
    """A wall-clock budget (None: none) and a progress callback (None: silent) for a search.

    `report` calls progress(line) past PROGRESS_AFTER_S, then about every PROGRESS_EVERY_S."""

    def __init__(self, budget_s: float | None = None, progress=None, label: str = "nlp"):
        self.budget_s, self.progress, self.label = budget_s, progress, label
        self.began = now()
        self.next_report = PROGRESS_AFTER_S

    def elapsed(self) -> float:
        return now() - self.began

    def remaining(self) -> float:
        return math.inf if self.budget_s is None else self.budget_s - self.elapsed()

    def exhausted(self) -> bool:
        return self.remaining() <= 0.0

    def report(self, stage: str, tried: int, best: float, measure: str = "d", counted: str = "candidates tried"):
        """A line "LABEL: STAGE, TRIED COUNTED, best MEASURE = BEST, ELAPSED s [of BUDGET s]" when one is due."""
        elapsed = self.elapsed()
        if self.progress is None or elapsed < self.next_report:
            return
        self.next_report = elapsed + PROGRESS_EVERY_S
        budget = "" if self.budget_s is None else f" of {self.budget_s:.3g} s"
        self.progress(f"{self.label}: {stage}, {tried} {counted}, best {measure} = {best:.2e}, "
                      f"{elapsed:.1f} s{budget}")
