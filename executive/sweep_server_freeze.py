"""The warm trial server's last preload: freeze every object its imports made (``gc.freeze``).

Imported last by the fork server of ``executive.sweep_warm`` (it is the last name of
``warm_modules``), never by a trial or the sweep. A forked trial inherits the server's heap
(~600 MB of imported modules) and its collector's counters; unfrozen, the trial's first full
collection, which ran while multiprocessing unpickled the trial's arguments, traversed every
inherited object, so it wrote to (and the kernel copied) nearly every page of that heap: 0.20-0.23
CPU-s per trial before the trial's first statement, ~1 s of wall time at load 15 (measured on
system B). Frozen in the server, the objects sit in the permanent generation of every child:
collections skip them, and the pages stay shared (14-16 ms of CPU from the fork to the trial's
first statement).
"""

import gc

gc.freeze()
