"""The timing method: warm-up frames, then repeats until the relative spread is small or a time cap is hit.

Times come from the measured code itself (the engine reports device-event times for GPU
phases and renders, host timers for CPU work); this module only decides how many repeats
to take and summarises them. The spread is the interquartile range over the median (IQR /
median) of the policy's `key` (frame ms by default). Set-up work (generation, upload) is
never inside a measured frame.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from collections.abc import Callable

import numpy as np

STOP_SPREAD = "spread"
STOP_TIME_CAP = "time_cap"
STOP_MAX_REPEATS = "max_repeats"


@dataclass(frozen=True)
class TimingPolicy:
    """Warm-up count, repeat bounds, target relative spread (IQR/median) and wall-time cap per configuration."""

    warmup: int = 1
    min_repeats: int = 3
    max_repeats: int = 20
    target_spread: float = 0.02
    time_cap_s: float = 10.0
    key: str = "frame_ms"

    def __post_init__(self):
        if self.warmup < 0 or self.min_repeats < 1 or self.max_repeats < self.min_repeats:
            raise ValueError(f"timing needs warmup >= 0 and 1 <= min_repeats <= max_repeats, got {self}")
        if not self.target_spread > 0 or not self.time_cap_s > 0:
            raise ValueError(f"timing needs target_spread > 0 and time_cap_s > 0, got {self}")


@dataclass(frozen=True)
class SpreadStats:
    """Median, quartiles and relative spread of repeated measurements."""

    count: int
    median: float
    q1: float
    q3: float

    @property
    def iqr(self) -> float:
        """Interquartile range q3 - q1."""
        return self.q3 - self.q1

    @property
    def relative_spread(self) -> float:
        """IQR / median (0 for a zero median with zero IQR, inf for a zero median otherwise)."""
        if self.median == 0:
            return 0.0 if self.iqr == 0 else math.inf
        return self.iqr / abs(self.median)


def spread_stats(values) -> SpreadStats:
    """Median and quartiles (linear interpolation) of a non-empty sequence of finite numbers."""
    arr = np.asarray(list(values), dtype=np.float64)
    if arr.size == 0:
        raise ValueError("spread_stats needs at least one value")
    q1, median, q3 = np.percentile(arr, [25, 50, 75])
    return SpreadStats(int(arr.size), float(median), float(q1), float(q3))


@dataclass
class Measurement:
    """The timed repeats of one configuration and why repeating stopped."""

    repeats: list
    warmup: int
    stop_reason: str
    wall_s: float

    def stats(self, key: str) -> SpreadStats:
        """SpreadStats of one timing key over the repeats."""
        return spread_stats(r[key] for r in self.repeats)


def _stop_reason(repeats: list, spent_s: float, policy: TimingPolicy) -> str | None:
    """Why a series of repeats stops now (spread, then time cap, then max repeats), or None to go on."""
    if len(repeats) >= policy.min_repeats:
        if spread_stats(r[policy.key] for r in repeats).relative_spread < policy.target_spread:
            return STOP_SPREAD
        if spent_s >= policy.time_cap_s:
            return STOP_TIME_CAP
    return STOP_MAX_REPEATS if len(repeats) >= policy.max_repeats else None


@dataclass
class _Series:
    """One frame function's repeats, its own time so far, and why it stopped or failed."""

    frame: Callable[[], dict]
    repeats: list = field(default_factory=list)
    spent_s: float = 0.0
    reason: str | None = None
    error: Exception | None = None


def measure_interleaved(frames: list, policy: TimingPolicy, clock: Callable[[], float] = time.perf_counter) -> list:
    """Measures several frame functions in rounds (A B C A B C ..., as asv and pyperf interleave), so drift of a
    shared machine falls on all of them alike: policy.warmup rounds (discarded), then rounds in which every frame
    still going runs once, until each stops by the rules of `measure` applied to its own repeats and its own time
    (warm-up included). Returns one Measurement per frame, or the exception that frame raised (it leaves the
    rounds; the others go on)."""
    series = [_Series(f) for f in frames]

    def call(s: _Series) -> dict | None:
        started = clock()
        try:
            result = s.frame()
            if policy.key not in result:
                raise KeyError(f"frame result lacks the timing key {policy.key!r}: {sorted(result)}")
            return result
        except Exception as err:
            s.error = err
            return None
        finally:
            s.spent_s += clock() - started

    for _ in range(policy.warmup):
        for s in series:
            if s.error is None:
                call(s)
    while True:
        active = [s for s in series if s.error is None and s.reason is None]
        if not active:
            break
        for s in active:
            result = call(s)
            if result is not None:
                s.repeats.append(result)
                s.reason = _stop_reason(s.repeats, s.spent_s, policy)
    return [
        s.error if s.error is not None else Measurement(s.repeats, policy.warmup, s.reason, s.spent_s) for s in series
    ]


def measure(
    frame: Callable[[], dict], policy: TimingPolicy, clock: Callable[[], float] = time.perf_counter
) -> Measurement:
    """Runs `frame` policy.warmup times (discarded), then repeats it until the spread of `policy.key` is under
    the target (after min_repeats), the wall-time cap is reached, or max_repeats; returns the repeats.

    `frame` returns a dict holding at least `policy.key`; the warm-up frames count towards the time cap.
    An exception of `frame` propagates.
    """
    (result,) = measure_interleaved([frame], policy, clock)
    if isinstance(result, Exception):
        raise result
    return result
