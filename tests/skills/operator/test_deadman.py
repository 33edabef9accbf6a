"""Dead-man monitor: alive while commands are fresh, tripped once they age past the timeout."""

from __future__ import annotations

from skills.operator.deadman import DeadmanMonitor


def test_fresh_commands_keep_it_alive_and_stale_ones_trip_it():
    m = DeadmanMonitor(0.5)
    m.start(10.0)
    assert m.check(10.2, None).alive  # start-up grace
    assert not m.check(10.6, None).alive
    assert m.check(10.6, 10.3).alive
    status = m.check(11.0, 10.3)
    assert not status.alive and status.seen and abs(status.age_s - 0.7) < 1e-9


def test_commands_from_before_the_start_do_not_count():
    m = DeadmanMonitor(0.5)
    m.start(10.0)
    status = m.check(10.6, 5.0)
    assert not status.alive and not status.seen
