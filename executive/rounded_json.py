"""JSON text of records whose numbers are rounded to 5 decimals, written by one compiled call.

A robot.jsonl line (``executive/robot_recording.py``) is ~200 numbers rounded by ``np.round(x,
5)`` between a fixed structure of keys and brackets. ``json.dumps`` spends most of its time in
Python's shortest round-trip float repr; for these numbers that repr has a closed form, so
:class:`RoundedJson` writes the whole line in one numba call, byte for byte what ``json.dumps``
writes.

Why the closed form is exact: a rounded value is ``d = fl(n / 1e5)`` for the integer
``n = rint(x * 1e5)``, and ``rint(d * 1e5)`` gives ``n`` back while ``|n| < 2**52``. For
``|d| < 1e9`` the spacing of doubles near ``d`` is far below ``1e-5``, so the shortest decimal
that reads back as ``d`` is ``n / 1e5`` itself with its trailing zeros dropped (any other
decimal of at most as many digits differs from it by at least ``1e-5``). Python writes it as
``<int>.<frac>`` (``.0`` when the fraction is zero, ``-0.0`` for a negative zero), and as
``<k>e-05`` for ``1 <= |n| <= 9`` (repr switches to an exponent below ``1e-4``). A value that is
not finite or not below ``1e9`` in magnitude makes the call return -1: the caller writes that
record with ``json.dumps`` instead.

The writer takes the values unrounded and rounds them itself: numpy's ``np.round(x, 5)`` is
``fl(rint(fl(x * 1e5)) / 1e5)``, so the text depends on ``n = rint(x * 1e5)`` alone (its sign
too: ``-0.0`` when ``n`` is a negative zero), and ``n`` of an already rounded value is that
value's own ``n`` (above): rounded or not, the bytes are those of ``json.dumps`` of
``np.round(values, 5)``, without the rounded array.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit

DECIMALS = 5
"""The rounding this encoder writes exactly (``np.round(x, DECIMALS)``)."""

MAX_ABS = 1e9
"""Largest magnitude written by the compiled call (larger values: the caller's fallback)."""

_MARK = "\x00"
"""Placeholder of a number in the template (json.dumps writes it as ``"\\u0000"``)."""

_ZERO, _MINUS, _DOT, _E = ord("0"), ord("-"), ord("."), ord("e")


@njit(cache=True)
def write_rounded(
    values: np.ndarray, seps: np.ndarray, offsets: np.ndarray, out: np.ndarray
) -> int:  # pragma: no cover - compiled; tests call it and compare with json.dumps
    """Write ``seps[offsets[i]:offsets[i+1]]`` then ``np.round(values[i], 5)`` as Python's repr,
    for each i, then the last separator; returns the length written into ``out`` (uint8), or -1
    when a value is not finite or ``|value| >= MAX_ABS`` (nothing usable is written then).
    Values already rounded are written as they are (rounding them again changes nothing).

    ``out`` must hold ``len(seps) + 24 * len(values)`` bytes (a value takes at most 1 + 10 + 1 + 5).
    """
    at = 0
    count = values.shape[0]
    for i in range(count):
        for j in range(offsets[i], offsets[i + 1]):
            out[at] = seps[j]
            at += 1
        x = values[i]
        if not (abs(x) < MAX_ABS):  # also NaN
            return -1
        n = np.rint(x * 1e5)  # np.round(x, 5) is n / 1e5, with n's sign (also -0.0)
        k = np.int64(abs(n))
        if n < 0.0 or (n == 0.0 and np.signbit(n)):
            out[at] = _MINUS
            at += 1
        if 0 < k < 10:  # below 1e-4 repr writes "<k>e-05"
            out[at] = _ZERO + k
            out[at + 1] = _E
            out[at + 2] = _MINUS
            out[at + 3] = _ZERO
            out[at + 4] = _ZERO + 5
            at += 5
            continue
        whole = k // 100000
        frac = k - whole * 100000
        if whole == 0:
            out[at] = _ZERO
            at += 1
        else:
            start = at
            while whole > 0:
                out[at] = _ZERO + whole % 10
                whole //= 10
                at += 1
            lo, hi = start, at - 1
            while lo < hi:
                out[lo], out[hi] = out[hi], out[lo]
                lo += 1
                hi -= 1
        out[at] = _DOT
        at += 1
        if frac == 0:
            out[at] = _ZERO
            at += 1
        else:
            digit = 10000
            while frac > 0:
                out[at] = _ZERO + frac // digit
                frac -= (frac // digit) * digit
                digit //= 10
                at += 1
    for j in range(offsets[count], seps.shape[0]):
        out[at] = seps[j]
        at += 1
    return at


class RoundedJson:
    """Compact JSON text of one record structure, with its numbers filled in per call.

    Args:
        template: the record with every number replaced by ``None`` (keys and nesting as they
            will be written); the numbers are filled in the order ``json.dumps`` writes them.

    Raises:
        ValueError: the template holds a number or a ``"\\x00"`` string of its own.
    """

    def __init__(self, template: Any) -> None:
        text = json.dumps(_marked(template), separators=(",", ":"), allow_nan=False)
        mark = json.dumps(_MARK)
        pieces = text.split(mark)
        self.count = len(pieces) - 1
        """How many numbers a record of this structure holds."""
        encoded = [p.encode("ascii") for p in pieces]
        self._seps = np.frombuffer(b"".join(encoded), dtype=np.uint8).copy()
        self._offsets = np.cumsum([0, *(len(p) for p in encoded[:-1])], dtype=np.int64)
        self._out = np.empty(len(self._seps) + 24 * self.count, dtype=np.uint8)

    def encode(self, values: np.ndarray) -> str | None:
        """The record's JSON text with ``np.round(values, DECIMALS)`` (float64, in order; rounded
        already or not), or None when a value is outside what the compiled writer does exactly
        (see module).

        Raises:
            ValueError: not ``count`` values.
        """
        if values.shape != (self.count,):
            raise ValueError(f"expected {self.count} values, got shape {values.shape}")
        n = write_rounded(values, self._seps, self._offsets, self._out)
        if n < 0:
            return None
        return self._out[:n].tobytes().decode("ascii")


def _marked(template: Any) -> Any:
    """``template`` with each None (a number's place) as the placeholder string."""
    if template is None:
        return _MARK
    if isinstance(template, dict):
        return {str(k): _marked(v) for k, v in template.items()}
    if isinstance(template, list | tuple):
        return [_marked(v) for v in template]
    if isinstance(template, str) and _MARK not in template:
        return template
    raise ValueError(f"a RoundedJson template holds only keys, lists and None, not {template!r}")


def places(counts: Sequence[int]) -> list[list[None]]:
    """Lists of ``None`` placeholders of the given lengths (a template's number lists)."""
    return [[None] * n for n in counts]
