"""Run metrics: last report wins, signals are stamped with the run's clock."""

from __future__ import annotations

from behaviours.context import LeafContext
from executive.bus import EventBus
from executive.metrics import RunMetrics


def test_report_keeps_the_last_value_per_name() -> None:
    metrics = RunMetrics()
    metrics.report("grasp_force_n", 10.0)
    metrics.report("grasp_force_n", 12.5)
    metrics.report("slips", 1)
    assert metrics.metrics == {"grasp_force_n": 12.5, "slips": 1}


def test_signals_are_stamped_with_the_bus_clock_and_drained_once() -> None:
    bus = EventBus(mirror_blackboard=False)
    metrics = RunMetrics(clock=bus.now_s)
    context = LeafContext(world=None, events=bus, metrics=metrics)
    bus.deliver(0.25)
    context.metrics.signal("force_n", 3.0)
    bus.deliver(0.5)
    context.metrics.signal("force_n", 4.0)
    assert [(s.stamp_s, s.value) for s in metrics.samples("force_n")] == [(0.25, 3.0), (0.5, 4.0)]
    assert len(metrics.drain()) == 2
    assert list(metrics.drain()) == []
    metrics.signal("other", 1)
    assert [s.name for s in metrics.drain()] == ["other"]
