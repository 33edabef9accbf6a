"""Stream clock: sender stamps mapped onto the run's clock for sources fed from another process."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.operator.stream_clock import StreamClock


def test_spacing_is_kept_and_the_fastest_delivery_sets_the_offset():
    clock = StreamClock()
    assert clock.map(10.0, [999.9, 1000.0]) == pytest.approx([9.9, 10.0])
    # this frame took 0.2 s less to arrive: the offset follows the faster delivery
    assert clock.map(10.2, [1000.4]) == pytest.approx([10.2])
    assert clock.offset_s == pytest.approx(-990.2)
    assert clock.map(11.0, [1000.5]) == pytest.approx([10.3])  # a late delivery stays old


@settings(max_examples=50, deadline=None)
@given(
    batches=st.lists(
        st.tuples(st.floats(0.0, 0.5), st.lists(st.floats(0.0, 0.2), max_size=5)), max_size=20
    )
)
def test_mapped_stamps_never_decrease_and_never_pass_the_run_time(batches):
    clock, now, sent, out = StreamClock(), 0.0, 50.0, []
    for advance, gaps in batches:
        now += advance
        stamps = []
        for gap in gaps:
            sent += gap
            stamps.append(sent)
        mapped = clock.map(now, stamps)
        assert all(s <= now for s in mapped)
        out += mapped
    assert out == sorted(out)
