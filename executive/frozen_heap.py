"""The objects that exist when the ticks start (imported modules, models, the tree) are frozen
out of Python's cyclic garbage collector for the run (``gc.freeze``).

A full (generation 2) collection traverses every tracked object: with MuJoCo, pinocchio, OpenCV
and the tree loaded that is 20-35 ms in the executive (measured on system A over zenoh, real
time: one 33.7 ms collection in a 4.5 s run, a tick that ran 3x over its 10 ms period) and as
long a stall of a served world's servo loop. Frozen, they sit in the permanent generation and
collections walk only what the run allocates; garbage cycles made before the freeze wait until
the thaw. Freezing and thawing splice lists (microseconds); nothing is collected or copied.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Freeze the heap for the ``with`` body; thaw it after, unless it was frozen before (a
    sweep trial forked from the frozen warm server: thawing would hand the server's inherited
    heap back to the collector, which would then write to, and so copy, every page of it)."""
    frozen_before = gc.get_freeze_count() > 0
    gc.freeze()
    try:
        yield
    finally:
        if not frozen_before:
            gc.unfreeze()
