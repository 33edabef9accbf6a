"""Shared helpers of the driver tests: small recording controllers."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.servo import CommandMode, ServoInput


class Recorder:
    """A controller that records its inputs and commands a fixed value (default: hold)."""

    def __init__(self, mode: CommandMode = CommandMode.POSITION, value: np.ndarray | None = None):
        self.mode = mode
        self.value = value
        self.inputs: list[ServoInput] = []

    def step(self, inp: ServoInput) -> np.ndarray:
        self.inputs.append(inp)
        if self.value is not None:
            return self.value
        return inp.q if self.mode == CommandMode.POSITION else np.zeros(len(inp.q))


@pytest.fixture
def recorder_cls() -> type[Recorder]:
    return Recorder
