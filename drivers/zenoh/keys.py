"""Key expressions of ambidex over zenoh: the one place every key is built.

World process ``<world>`` (one robot, all its arms), executive ``<name>``, operator ``<name>``:

=================================================  =======  ===================================
key expression                                     how      what
=================================================  =======  ===================================
``ambidex/<world>/alive``                          token    liveliness of a world process
``ambidex/<world>/info``                           query    arms, groups, frames, cameras, rate
``ambidex/<world>/<arm>/state``                    put      measured joint state (decimated)
``ambidex/<world>/<arm>/open``                     query    open a session; reply: id or error
``ambidex/<world>/<arm>/session/<id>/cmd``         put/qry  one session command + seq; ack on status
``ambidex/<world>/<arm>/session/<id>/setpoint``    put      streamed targets + seq, latest wins
``ambidex/<world>/<arm>/session/<id>/status``      put/qry  acks of cmd puts; a status on query
``ambidex/<world>/<arm>/monitor/<op>``             query    attach / report / reset / detach
``ambidex/<world>/step``                           put      advance one period (real time: wait)
``ambidex/<world>/_step/session/<id>/status``      put      a step's reply (its seq as ack)
``ambidex/<world>/keepalive``                      put      the executive is alive
``ambidex/<world>/state``                          query    measurement now (read lazily)
``ambidex/<world>/camera/<name>``                  query    snapshot, then fetch one frame
``ambidex/<world>/gripper/<name>``                 query    open / close / move a gripper
``ambidex/<world>/truth``                          put/qry  true object and frame poses (sim)
``ambidex/executive/<name>/alive``                 token    liveliness of an executive
``ambidex/executive/<name>/listens/<operator>``    token    a run takes operator's events now
``ambidex/operator/<name>/events``                 put      typed events and commands (JSON)
``ambidex/operator/<name>/alive``                  token    liveliness of an operator source
=================================================  =======  ===================================

Names are single chunks: no ``/``, ``*``, ``$``, ``?``, ``#`` or whitespace (``check_name``).
"""

from __future__ import annotations

import re

from ambidex.errors import ConfigError

ROOT = "ambidex"
"""First chunk of every key."""

_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")
RESERVED_WORLD_NAMES = frozenset({"executive", "operator"})
"""Second chunks that are not world names (they hold executives and operators)."""


def check_name(name: str, what: str = "name") -> str:
    """``name`` if it is one key chunk of letters, digits, ``_``, ``.``, ``-``.

    Raises:
        ConfigError: empty, or with ``/``, wildcards or other characters zenoh reserves.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(
            f"{what} {name!r} cannot be a zenoh key chunk: use letters, digits, '_', '.', '-'"
        )
    return name


def _world(world: str) -> str:
    check_name(world, "world name")
    if world in RESERVED_WORLD_NAMES:
        raise ConfigError(
            f"world name {world!r} is reserved (keys ambidex/{world}/... hold "
            f"{world}s); choose another --name"
        )
    return f"{ROOT}/{world}"


def world_alive(world: str) -> str:
    """Liveliness token of a world process."""
    return f"{_world(world)}/alive"


def world_alive_any() -> str:
    """Every world's liveliness token (for discovery)."""
    return f"{ROOT}/*/alive"


def world_info(world: str) -> str:
    """Queryable: the world's description (arms, groups, frames, cameras, servo rate, robot)."""
    return f"{_world(world)}/info"


def arm_state(world: str, arm: str) -> str:
    """Put: measured state of an arm (decimated)."""
    return f"{_world(world)}/{check_name(arm, 'arm name')}/state"


def arm_open(world: str, arm: str) -> str:
    """Query: open a controller session on an arm; the reply carries its id or the refusal."""
    return f"{_world(world)}/{check_name(arm, 'arm name')}/open"


def arm_open_any(world: str) -> str:
    """Every arm's open queryable of a world."""
    return f"{_world(world)}/*/open"


def _session(world: str, arm: str, session_id: str) -> str:
    return (
        f"{_world(world)}/{check_name(arm, 'arm name')}/session/"
        f"{check_name(session_id, 'session id')}"
    )


def session_cmd(world: str, arm: str, session_id: str) -> str:
    """Query: one session command (or ``close``); the reply is the acknowledgement."""
    return f"{_session(world, arm, session_id)}/cmd"


def session_cmd_any(world: str) -> str:
    """Every session's command queryable of a world."""
    return f"{_world(world)}/*/session/*/cmd"


def session_setpoint(world: str, arm: str, session_id: str) -> str:
    """Put: streamed targets of a session (no acknowledgement)."""
    return f"{_session(world, arm, session_id)}/setpoint"


def session_setpoint_any(world: str) -> str:
    """Every session's setpoint key of a world."""
    return f"{_world(world)}/*/session/*/setpoint"


def session_status(world: str, arm: str, session_id: str) -> str:
    """Put after servo steps, and queryable: a session's ``ServoStatus``."""
    return f"{_session(world, arm, session_id)}/status"


def session_status_any(world: str) -> str:
    """Every session's status key of a world."""
    return f"{_world(world)}/*/session/*/status"


def ack_wake(world: str) -> str:
    """Put, within the executive's own session only: an empty sample that matches
    ``session_status_any`` and ends a wait for an acknowledgement (``sequencing.AckChannel``)."""
    return f"{_world(world)}/_ack_wake/session/_/status"


def monitor(world: str, arm: str, op: str) -> str:
    """Query: monitor operation ``op`` (``attach``, ``report``, ``reset``, ``detach``)."""
    return f"{_world(world)}/{check_name(arm, 'arm name')}/monitor/{check_name(op, 'operation')}"


def monitor_any(world: str) -> str:
    """Every arm's monitor queryables of a world."""
    return f"{_world(world)}/*/monitor/*"


def world_step(world: str) -> str:
    """Put: advance by N servo periods (lock-step; real time: wait for progress), keep-alive and
    the tick's setpoints carried, with its ``seq``; the reply is put on ``step_ack``."""
    return f"{_world(world)}/step"


def step_ack(world: str, reply_to: str) -> str:
    """Put by the world: the reply to a ``step`` of the executive whose steps carry
    ``reply_to`` (its ``ack`` is the step's ``seq``). Shaped as a session's status key so that
    the executive's one acknowledgement channel (``AckChannel``, subscribed to
    ``session_status_any``) keeps the step replies as the acknowledgements of "session"
    ``reply_to`` (``step-<hex>``; sessions' wire ids are ``s1``, ``s2``, ...)."""
    return f"{_world(world)}/_step/session/{check_name(reply_to, 'step reply id')}/status"


def world_state(world: str) -> str:
    """Query: the measurement, whole configuration and gripper states now.

    Lock-step reads it only when a leaf reads the state: a simulated JointIO draws its noise
    when a sample is first read, so reading eagerly would change the draws of a seeded run.
    """
    return f"{_world(world)}/state"


def world_truth(world: str) -> str:
    """Put after each step while someone subscribes, and query: a simulation's true object
    poses and arm frame poses (a closed-loop operator's eyes; ``drivers/zenoh/truth_link.py``)."""
    return f"{_world(world)}/truth"


def world_truth_any() -> str:
    """The truth keys of every world (what an operator identity may read)."""
    return f"{ROOT}/*/truth"


def world_keepalive(world: str) -> str:
    """Put: the executive is alive."""
    return f"{_world(world)}/keepalive"


def camera(world: str, name: str) -> str:
    """Query: capture one frame of a camera."""
    return f"{_world(world)}/camera/{check_name(name, 'camera name')}"


def camera_any(world: str) -> str:
    """Every camera queryable of a world."""
    return f"{_world(world)}/camera/*"


def executive_alive(name: str) -> str:
    """Liveliness token of an executive."""
    return f"{ROOT}/executive/{check_name(name, 'executive name')}/alive"


def executive_alive_any() -> str:
    """Every executive's liveliness token."""
    return f"{ROOT}/executive/*/alive"


def operator_events(name: str) -> str:
    """Put: an operator source's typed events and commands (JSON, source stamp, sequence)."""
    return f"{ROOT}/operator/{check_name(name, 'operator name')}/events"


def operator_alive(name: str) -> str:
    """Liveliness token of an operator source."""
    return f"{ROOT}/operator/{check_name(name, 'operator name')}/alive"


def world_any(world: str) -> str:
    """Every key under a world (for access-control rules)."""
    return f"{_world(world)}/**"


def gripper(world: str, name: str) -> str:
    """Query: a gripper command (``open``, ``close``, ``move``)."""
    return f"{_world(world)}/gripper/{check_name(name, 'gripper name')}"


def gripper_any(world: str) -> str:
    """Every gripper queryable of a world."""
    return f"{_world(world)}/gripper/*"


def executive_listens(executive: str, operator: str) -> str:
    """Liveliness token of a run that listens to an operator's events from its first tick on
    (an operator process started with ``--wait-executive`` starts its clock when it appears)."""
    return (
        f"{ROOT}/executive/{check_name(executive, 'executive name')}/listens/"
        f"{check_name(operator, 'operator name')}"
    )


def executive_listens_any(operator: str) -> str:
    """Every run's token that it listens to operator ``operator``."""
    return f"{ROOT}/executive/*/listens/{check_name(operator, 'operator name')}"
