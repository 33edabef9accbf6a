"""Records as JSON-ready Python data: the one walk behind both serialisers of session records.

``ambidex.session.to_message`` (strict JSON for recordings, logs and browsers: non-finite floats
as null, every field written, arrays as lists) and ``drivers.zenoh.wire.plain`` (the zenoh wire:
floats kept exactly, NaN included) are both :func:`plain_encoder` walks. What is the same in both
lives here: a record (a dataclass) becomes a dict with its class name in ``"type"`` and its fields
in order; enums become their values, pydantic models their fields, tuples lists, mappings dicts
with string keys, numpy scalars Python numbers. What differs is chosen by the caller:

- ``strict``: non-finite floats become None (strict JSON; a JSON.parse in a browser refuses
  NaN), and a pydantic model is dumped in its JSON mode; otherwise floats pass as they are (the
  wire writes NaN and infinities as JSON5 tokens: a status's ``stamp_s`` is NaN before the first
  step and must survive the trip) and a model is dumped in Python mode and walked;
- ``fields_of``: which fields of a record class are written, and which may be left out at their
  default (the wire's version 2 leaves out a None or empty default; the decoder restores it);
- ``array``: how a numpy array is written (the wire sends a large float array as base64 bytes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from enum import StrEnum
from typing import Any

import numpy as np
from pydantic import BaseModel

FieldTable = tuple[tuple[str, bool, bool], ...]
"""Per field of a record class, in order: its name, whether it is left out when None, whether it
is left out when an empty tuple, list or dict."""

Encoder = Callable[[Any], Any]
"""A walk: any value -> JSON-ready Python data."""

_EMPTY = (tuple, list, dict)


def every_field(cls: type) -> FieldTable:
    """The field table that writes every field of ``cls`` (a dataclass), none left out."""
    return tuple((f.name, False, False) for f in dataclasses.fields(cls))


def plain_encoder(
    *,
    strict: bool,
    fields_of: Callable[[type], FieldTable] = every_field,
    array: Encoder | None = None,
) -> Encoder:
    """The walk that turns values (records, arrays, enums, models, containers) into JSON data.

    Args:
        strict: non-finite floats become None and pydantic models are dumped in JSON mode
            (strict JSON); False keeps every float as it is.
        fields_of: the field table of a record class (called once per class, then cached).
        array: writes a numpy array; default: its nested lists (walked when ``strict``).

    Returns:
        The walk, a function of one value.
    """
    scalars: tuple[type, ...] = (int, str, bool) if strict else (float, int, str, bool)
    tables: dict[type, FieldTable] = {}
    model_mode = "json" if strict else "python"

    def lists(value: np.ndarray) -> Any:
        return walk(value.tolist()) if strict else value.tolist()

    write_array = lists if array is None else array

    def walk(value: Any) -> Any:
        t = type(value)
        if value is None or t in scalars:
            return value
        if t is tuple or t is list:
            return [v if v is None or type(v) in scalars else walk(v) for v in value]
        if t is dict:
            return {
                str(k): v if v is None or type(v) in scalars else walk(v) for k, v in value.items()
            }
        if t is np.ndarray:
            return write_array(value)
        if t is float:  # strict only: the other walk passed it as a scalar
            return value if math.isfinite(value) else None
        if isinstance(value, StrEnum):
            return value.value
        table = tables.get(t)
        if table is None and dataclasses.is_dataclass(value) and not isinstance(value, type):
            table = tables[t] = fields_of(t)
        if table is not None:
            out: dict[str, Any] = {"type": t.__name__}
            for name, none_default, empty_default in table:
                v = getattr(value, name)
                if v is None:
                    if not none_default:
                        out[name] = None
                elif type(v) in scalars:
                    out[name] = v
                elif not (empty_default and type(v) in _EMPTY and not v):
                    out[name] = walk(v)
            return out
        if isinstance(value, np.ndarray):
            return write_array(value)
        if isinstance(value, BaseModel):
            return walk(value.model_dump(mode=model_mode))
        if isinstance(value, Mapping):
            return {str(k): walk(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [walk(v) for v in value]
        if isinstance(value, np.floating | np.integer | np.bool_):
            return walk(value.item())
        if isinstance(value, float):  # a float subclass
            return walk(float(value))
        return value

    return walk
