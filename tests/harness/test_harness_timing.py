"""The timing method: warm-up, repeats until IQR/median < target or a time cap, median and IQR."""

from __future__ import annotations

import math

import pytest

from harness.run.timing import (
    STOP_MAX_REPEATS,
    STOP_SPREAD,
    STOP_TIME_CAP,
    TimingPolicy,
    measure,
    measure_interleaved,
    spread_stats,
)


class FakeClock:
    """A clock advanced by the fake frames, so tests never depend on real time."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def frames(values, clock, seconds_per_frame=0.1):
    """A frame function returning the given frame_ms values in turn (then the last one forever)."""
    calls = {"n": 0}

    def frame():
        i = min(calls["n"], len(values) - 1)
        calls["n"] += 1
        clock.now += seconds_per_frame
        return {"frame_ms": values[i]}

    return frame, calls


def test_spread_stats_median_quartiles_and_relative_spread():
    s = spread_stats([1.0, 2.0, 3.0, 4.0, 100.0])
    assert (s.median, s.q1, s.q3) == (3.0, 2.0, 4.0)
    assert s.iqr == 2.0 and s.relative_spread == pytest.approx(2.0 / 3.0)
    assert spread_stats([0.0, 0.0]).relative_spread == 0.0
    assert math.isinf(spread_stats([-1.0, 0.0, 1.0]).relative_spread)
    with pytest.raises(ValueError):
        spread_stats([])


def test_stops_when_spread_is_under_target_and_discards_warmup():
    clock = FakeClock()
    frame, calls = frames([500.0, 10.0, 10.01, 10.02, 10.0], clock)
    m = measure(
        frame, TimingPolicy(warmup=1, min_repeats=3, max_repeats=10, target_spread=0.02, time_cap_s=60), clock=clock
    )
    assert m.stop_reason == STOP_SPREAD
    assert [r["frame_ms"] for r in m.repeats] == [10.0, 10.01, 10.02]  # the 500 ms warm-up is not a repeat
    assert calls["n"] == 4 and m.warmup == 1


def test_noisy_frames_stop_at_the_time_cap_after_min_repeats():
    clock = FakeClock()
    frame, _ = frames([1.0, 5.0, 1.0, 9.0, 1.0, 7.0, 2.0, 8.0], clock, seconds_per_frame=1.0)
    m = measure(
        frame, TimingPolicy(warmup=0, min_repeats=3, max_repeats=50, target_spread=0.02, time_cap_s=4.5), clock=clock
    )
    assert m.stop_reason == STOP_TIME_CAP
    assert len(m.repeats) == 5  # the cap is checked after each repeat once min_repeats are in


def test_min_repeats_are_taken_even_past_the_cap_and_max_repeats_bounds():
    clock = FakeClock()
    frame, _ = frames([1.0, 3.0, 2.0, 4.0], clock, seconds_per_frame=10.0)
    m = measure(
        frame, TimingPolicy(warmup=0, min_repeats=3, max_repeats=10, target_spread=0.02, time_cap_s=1), clock=clock
    )
    assert len(m.repeats) == 3 and m.stop_reason == STOP_TIME_CAP
    assert m.stats("frame_ms").median == 2.0
    clock = FakeClock()
    frame, _ = frames([1.0, 3.0, 2.0, 4.0], clock, seconds_per_frame=0.01)
    m = measure(
        frame, TimingPolicy(warmup=0, min_repeats=2, max_repeats=4, target_spread=0.02, time_cap_s=100), clock=clock
    )
    assert len(m.repeats) == 4 and m.stop_reason == STOP_MAX_REPEATS


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(min_repeats=0),
        dict(min_repeats=5, max_repeats=4),
        dict(warmup=-1),
        dict(target_spread=0),
        dict(time_cap_s=0),
    ],
)
def test_invalid_policies_are_rejected(kwargs):
    with pytest.raises(ValueError):
        TimingPolicy(**kwargs)


def test_frame_without_the_key_is_an_error():
    with pytest.raises(KeyError, match="frame_ms"):
        measure(lambda: {"render_ms": 1.0}, TimingPolicy(warmup=0))


def test_interleaved_frames_run_in_rounds_and_stop_on_their_own_rules():
    clock = FakeClock()
    order = []

    def named(name, values, seconds):
        frame, _ = frames(values, clock, seconds_per_frame=seconds)

        def wrapped():
            order.append(name)
            return frame()

        return wrapped

    steady = named("A", [5.0, 5.0, 5.0, 5.0], 0.1)  # spread 0 after min_repeats
    noisy = named("B", [1.0, 9.0, 1.0, 9.0, 1.0, 9.0], 1.0)  # never settles: stops on its own time cap
    policy = TimingPolicy(warmup=1, min_repeats=2, max_repeats=50, target_spread=0.02, time_cap_s=4.5)
    a, b = measure_interleaved([steady, noisy], policy, clock=clock)
    assert order[:6] == ["A", "B", "A", "B", "A", "B"]  # warm-up round, then repeats A B A B ...
    assert a.stop_reason == STOP_SPREAD and len(a.repeats) == 2
    assert b.stop_reason == STOP_TIME_CAP and len(b.repeats) == 4  # 1 s warm-up + 4 repeats reach 4.5 s of its own
    assert b.wall_s == pytest.approx(5.0) and a.wall_s == pytest.approx(0.3)


def test_a_failing_frame_leaves_the_rounds_and_the_others_finish():
    clock = FakeClock()
    good, _ = frames([2.0, 2.0, 2.0], clock)

    def bad():
        raise RuntimeError("no tree")

    policy = TimingPolicy(warmup=1, min_repeats=3, max_repeats=3, target_spread=0.02, time_cap_s=60)
    first, second = measure_interleaved([bad, good], policy, clock=clock)
    assert isinstance(first, RuntimeError) and "no tree" in str(first)
    assert len(second.repeats) == 3
    with pytest.raises(RuntimeError, match="no tree"):
        measure(bad, policy, clock=clock)
