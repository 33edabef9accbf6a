"""``frozen_heap``: the run's collections skip what existed before it, and the heap is thawed
after, unless it was frozen before (a sweep trial of the frozen warm server)."""

from __future__ import annotations

import gc

import pytest

from executive.frozen_heap import frozen_heap


@pytest.fixture(autouse=True)
def thawed() -> None:
    gc.unfreeze()


def test_the_heap_is_frozen_during_the_body_and_thawed_after() -> None:
    before = [object() for _ in range(10)]
    with frozen_heap():
        assert gc.get_freeze_count() >= len(before)
        cycle: list[object] = []
        cycle.append(cycle)  # garbage made during the run is still collected
        del cycle
        assert gc.collect() >= 1
    assert gc.get_freeze_count() == 0


def test_a_heap_frozen_before_stays_frozen() -> None:
    gc.freeze()
    frozen = gc.get_freeze_count()
    with frozen_heap():
        pass
    assert gc.get_freeze_count() >= frozen > 0
    gc.unfreeze()


def test_the_heap_is_thawed_when_the_body_raises() -> None:
    with pytest.raises(RuntimeError, match="boom"), frozen_heap():
        raise RuntimeError("boom")
    assert gc.get_freeze_count() == 0
