"""``log`` leaf: write a message to the run log and succeed."""

from __future__ import annotations

import logging
from enum import StrEnum

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.registry import register_leaf

LOGGER = logging.getLogger("ambidex.tree")


class LogLevel(StrEnum):
    """Python logging level of a ``log`` message."""

    DEBUG = "debug"
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class LogParams(BaseModel):
    """Parameters of ``log``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    message: str = Field(..., description="text to log")
    level: LogLevel = Field(LogLevel.INFO, description="debug, info, warning or error")


@register_leaf("log", LogParams, category="core")
class Log(py_trees.behaviour.Behaviour):
    """Log a message (logger ``ambidex.tree``) and succeed."""

    def __init__(self, name: str, params: LogParams) -> None:
        super().__init__(name)
        self.params = params
        self._level = logging.getLevelNamesMapping()[params.level.upper()]

    def update(self) -> Status:
        """Log and succeed."""
        LOGGER.log(self._level, "%s: %s", self.name, self.params.message)
        self.feedback_message = self.params.message
        return Status.SUCCESS
