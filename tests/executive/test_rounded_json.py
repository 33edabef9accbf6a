"""The compiled writer of rounded records writes what json.dumps writes, or refuses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from executive.rounded_json import MAX_ABS, RoundedJson

TEMPLATE = {
    "q": {"left": [None] * 3, "none": []},
    "links": {"base/world": [None] * 7, "caf\u00e9": [None] * 2},
    "objects": {},
    "qpos": [None] * 5,
}


def _dumps(values: list[float]) -> str:
    record = {
        "q": {"left": values[0:3], "none": []},
        "links": {"base/world": values[3:10], "caf\u00e9": values[10:12]},
        "objects": {},
        "qpos": values[12:17],
    }
    return json.dumps(record, separators=(",", ":"), allow_nan=False)


def test_rounded_values_of_every_magnitude_are_written_as_json_dumps_writes_them() -> None:
    enc = RoundedJson(TEMPLATE)
    assert enc.count == 17
    rng = np.random.default_rng(7)
    for k in range(3000):
        scale = 10.0 ** rng.integers(-6, 9)
        values = np.round(rng.normal(size=enc.count) * scale, 5)
        values[k % enc.count] = (-0.0, 0.0, 3e-5, -7e-5, 1.0, -2.5)[k % 6]
        assert enc.encode(values) == _dumps(values.tolist()), values


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, MAX_ABS, -2 * MAX_ABS])
def test_a_value_the_writer_cannot_write_exactly_gives_none(bad: float) -> None:
    enc = RoundedJson(TEMPLATE)
    values = np.zeros(enc.count)
    values[5] = bad
    assert enc.encode(values) is None


def test_wrong_counts_and_templates_holding_numbers_are_refused() -> None:
    enc = RoundedJson(TEMPLATE)
    with pytest.raises(ValueError, match="expected 17 values"):
        enc.encode(np.zeros(3))
    with pytest.raises(ValueError, match="holds only keys, lists and None"):
        RoundedJson({"q": [1.0]})


def test_unrounded_values_are_written_as_json_dumps_writes_them_rounded() -> None:
    """The writer rounds itself: the text of ``x`` is that of ``np.round(x, 5)``, also next to
    the rounding boundaries, for the negative zeros rounding makes and below ``1e-4``."""
    enc = RoundedJson(TEMPLATE)
    rng = np.random.default_rng(11)
    edges = np.array([-0.4e-5, -0.5e-5, 0.5e-5, 1.5e-5, -2.5e-5, 4.9999e-5, -1e-12, 0.123455])
    for k in range(3000):
        scale = 10.0 ** rng.integers(-7, 9)
        values = rng.normal(size=enc.count) * scale
        values[k % enc.count] = edges[k % len(edges)] + (k % 3 - 1) * 1e-21
        rounded = np.round(values, 5)
        assert enc.encode(values) == enc.encode(rounded) == _dumps(rounded.tolist()), values
