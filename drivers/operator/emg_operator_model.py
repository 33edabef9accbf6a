"""Closed-loop EMG operator of system C: a simulated person watching the world, as synthetic EMG.

Each poll (once before every tick) the operator model (``skills.operator.emg_operator``) is
given the true hand-object offset: the arm's grasp frame at the measured joints (a position-
controlled arm's true pose) against the true object pose (``World.ground_truth``, which exists
only in simulation: the operator stands in for a person's eyes, it is not a sensor the tree
reads). The contractions it decides are appended to a live activation profile, rendered by the
synthetic EMG model (``skills.operator.emg_synthesis``) and decoded by the same chain as any EMG
stream (``drivers.operator.emg_events.EmgEventSource``): the tree gets only what the decoder
makes of the signal. Each decided contraction is also published as an ``operator_intent`` event
(what the person meant, the depth seen and the true one) for the recording; no leaf reads it.

The source needs the world: the runner calls ``bind_world`` before the first poll
(``drivers.interfaces.WorldObserver``). It reads only ``WatchedWorld``'s part of it, which an
in-process or remote ``World`` has, and so does an operator process's read-only view of a served
world's truth (``drivers.zenoh.truth_link.RemoteTruth``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from ambidex.errors import ConfigError, DriverError
from ambidex.events import Event, EventSink
from drivers.interfaces import GroundTruth
from drivers.operator.emg_events import EmgEventSource
from drivers.operator.emg_synthetic import SyntheticEmgSource
from skills.operator.emg_calibration import EmgThresholds
from skills.operator.emg_contraction import ContractionParams
from skills.operator.emg_envelope import EmgEnvelopeParams
from skills.operator.emg_operator import Contraction, EmgOperatorModel
from skills.operator.emg_synthesis import (
    CLASS_ACTIVATION,
    EmgSynthesisParams,
    LiveActivationProfile,
)
from skills.operator.hand_object_offset import HandObjectOffset, hand_object_offset

INTENT_EVENT = "operator_intent"
"""Event published for every contraction the model decides (recording and metrics only)."""


class WatchedArm(Protocol):
    """What the operator reads of an arm: its frames by role and their true poses."""

    @property
    def frames(self) -> Mapping[str, str]: ...
    def frame_pose(self, frame: str) -> np.ndarray:
        """``T_world_frame`` [m] of a named frame now."""


class WatchedRobot(Protocol):
    """What the operator reads of a robot: its arms."""

    @property
    def arms(self) -> Mapping[str, WatchedArm]: ...


class WatchedWorld(Protocol):
    """What the operator reads of a world (a ``drivers.interfaces.World`` has it)."""

    @property
    def name(self) -> str: ...
    @property
    def robot(self) -> WatchedRobot: ...
    @property
    def ground_truth(self) -> GroundTruth | None: ...


class ClosedLoopEmgOperator:
    """An ``EventSource`` of EMG commands from an operator model that watches the world.

    Args:
        model: the operator's decision loop.
        thresholds: the operator's calibration (in the calibration posture).
        synthesis: the signal model (in the posture of the trial).
        seed: seeds the signal.
        object_name: the object the operator wants grasped (a ground-truth name).
        object_axis: its main axis in its own frame (0 x, 1 y, 2 z).
        arm: the arm whose hand the operator watches.
        frame_role: the arm's frame the operator watches (the tree's grasp frame).
        envelope: envelope chain settings of the decoder.
        detector: contraction detector settings of the decoder.
        source_name: the ``source`` stamped on the decoded events.
    """

    def __init__(
        self,
        model: EmgOperatorModel,
        thresholds: EmgThresholds,
        synthesis: EmgSynthesisParams,
        seed: int,
        object_name: str = "can",
        object_axis: int = 2,
        arm: str = "arm",
        frame_role: str = "gripper",
        envelope: EmgEnvelopeParams | None = None,
        detector: ContractionParams | None = None,
        source_name: str = "emg",
    ) -> None:
        self.model = model
        self.profile = LiveActivationProfile()
        self.decoder = EmgEventSource(
            SyntheticEmgSource(self.profile, synthesis, seed, thresholds.channels),
            thresholds,
            envelope,
            detector,
            source_name,
        )
        self.object_name = object_name
        self.object_axis = object_axis
        self.arm_name = arm
        self.frame_role = frame_role
        self.source_name = source_name
        self.last_offset: HandObjectOffset | None = None
        """The latest true offset given to the model."""
        self._truth: GroundTruth | None = None
        self._arm: WatchedArm | None = None
        self._frame = ""

    def bind_world(self, world: WatchedWorld) -> None:
        """Watch ``world``: its ground truth for the object, its arm for the hand.

        Raises:
            ConfigError: the world has no ground truth (a remote or real world), no such object,
                arm or frame role (each listing what there is).
        """
        truth = world.ground_truth
        if truth is None:
            raise ConfigError(
                f"emg_operator: world '{world.name}' has no ground truth (a real robot); the "
                "closed-loop operator model needs a simulated world (in-process or served by "
                "ambidex serve), or use a scripted 'emg:' timeline"
            )
        if self.object_name not in truth.objects:
            raise ConfigError(
                f"emg_operator: no object '{self.object_name}' in world '{world.name}'; objects "
                f"are {list(truth.objects)}"
            )
        arms = world.robot.arms
        if self.arm_name not in arms:
            raise ConfigError(
                f"emg_operator: no arm '{self.arm_name}' in world '{world.name}'; arms are "
                f"{sorted(arms)}"
            )
        arm = arms[self.arm_name]
        if self.frame_role not in arm.frames:
            raise ConfigError(
                f"emg_operator: arm '{self.arm_name}' has no '{self.frame_role}' frame; its "
                f"frame roles are {sorted(arm.frames)}"
            )
        self._truth, self._arm, self._frame = truth, arm, arm.frames[self.frame_role]

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Show the model the world at ``now_s``, render its contraction, decode the EMG."""
        if self._truth is None or self._arm is None:
            raise DriverError(
                "emg_operator: polled before bind_world; the runner binds it to the world "
                "(run it with 'ambidex run' on a scene)"
            )
        offset = hand_object_offset(
            self._arm.frame_pose(self._frame),
            self._truth.object_pose(self.object_name),
            self.object_axis,
        )
        self.last_offset = offset
        contraction = self.model.update(now_s, offset)
        if contraction is not None:
            self._render(contraction)
            sink.publish_event(Event(INTENT_EVENT, "operator_model", now_s, _payload(contraction)))
        self.decoder.poll(now_s, sink)

    def _render(self, c: Contraction) -> None:
        flexor, extensor = (min(1.0, c.strength * a) for a in CLASS_ACTIVATION[c.emg_class])
        self.profile.append(c.start_s, flexor, extensor)
        self.profile.append(c.end_s, 0.0, 0.0)


def _payload(c: Contraction) -> dict[str, object]:
    return {
        "emg_class": c.emg_class.value,
        "duration_s": c.duration_s,
        "strength": round(c.strength, 4),
        "seen_depth_m": None if c.seen_depth_m is None else round(c.seen_depth_m, 5),
        "true_depth_m": round(c.true_depth_m, 5),
    }
