"""zenoh session configuration for every ambidex process: endpoints, mode, mutual TLS and ACL.

One builder, ``config_for``, serves the world, the executive and operator sources, with or
without security. Security is on by default outside loopback: without a security directory an
endpoint that is not 127.0.0.0/8, ::1 or localhost is refused unless ``AMBIDEX_ZENOH_INSECURE=1``.
With a security directory (made by ``make_certificates`` / ``ambidex certs``):

- every link is TLS with mutual authentication: both ends show a certificate signed by the
  directory's CA; a process without one cannot finish the handshake;
- the world is the only process that listens, in ``router`` mode, and enforces an access-control
  list keyed on the certificate common name of each link (``access_control_for``); executives
  and operators are ``client`` sessions that listen nowhere and connect to the world only;
- multicast and gossip scouting are off, so no process learns another's address and links to it
  directly. A zenoh router's ACL applies to the links it terminates: two peers linked to each
  other bypass it. With one listener that is the enforcing world, every message crosses the ACL.

The ACL (deny by default):

==============  ========================================================================
identity role   may
==============  ========================================================================
executive       everything under ``ambidex/**`` (open sessions, commands, setpoints, step,
                keep-alive, cameras, state, liveliness) except publishing as an operator
operator-NAME   put and hold liveliness tokens under ``ambidex/operator/NAME/**`` only (its
                own name); watch (not hold) executives' liveliness tokens
                ``ambidex/executive/**``; read (subscribe, query) a simulation's truth
                ``ambidex/*/truth`` (a closed-loop operator's eyes); nothing else
world           nothing over a link: the world publishes from its own session
==============  ========================================================================
"""

from __future__ import annotations

import ipaddress
import json
import os
import stat
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh

from ambidex.errors import ConfigError
from drivers.zenoh.certificates import (
    CA_CERT_FILE,
    Identity,
    identity_files,
    operator_name,
    read_identities,
)
from drivers.zenoh.keys import ROOT, check_name, world_truth_any
from drivers.zenoh.liveliness import apply_lease

ROLES: tuple[str, ...] = ("executive", "world", "operator")
MODES: tuple[str, ...] = ("peer", "client", "router")

ALL_MESSAGES: tuple[str, ...] = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
"""Every message kind zenoh's access control filters (zenoh 1.x ``AclMessage``)."""

OPERATOR_KEYS = f"{ROOT}/operator/**"
"""Keys only operator identities may publish on (each under its own name, ``operator_keys``)."""

EXECUTIVE_KEYS = f"{ROOT}/executive/**"
"""Liveliness tokens of executives: operators may watch them (to start with one), not hold them."""

ALL_KEYS = f"{ROOT}/**"
"""Keys of ambidex; the zenoh admin space ``@/**`` is outside and denied to every link."""


def config_for(
    role: str,
    security_dir: Path | None,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    mode: str = "peer",
    identity: str | None = None,
) -> zenoh.Config:
    """Build the zenoh configuration of one ambidex process.

    Args:
        role: "executive", "world" or "operator".
        security_dir: directory made by ``ambidex certs DIR``, or None for a plain session.
        listen: endpoints to listen on, e.g. ["tcp/127.0.0.1:7447"]; with security ``tcp/``
            endpoints become ``tls/`` ones (``secure_endpoint``).
        connect: endpoints to connect to.
        mode: zenoh mode, "peer", "client" or "router". With security the world must be a
            "router" and every other role a "client" that does not listen (see module docstring).
        identity: certificate identity in ``security_dir`` (default: the role's name, e.g. a
            second operator made with ``ambidex certs DIR --operator alice`` is "operator-alice").

    Returns:
        A zenoh.Config with multicast and gossip scouting off (links are only the endpoints given).

    Raises:
        ConfigError: unknown role or mode; without security, an endpoint outside loopback
            (unless ``AMBIDEX_ZENOH_INSECURE=1``); with security, a topology that would let
            peers link around the world's ACL, an endpoint that is neither TCP nor TLS, a
            missing identity or a key file that others can read.
    """
    if role not in ROLES:
        raise ConfigError(f"unknown zenoh role {role!r}; choose one of {', '.join(ROLES)}")
    if mode not in MODES:
        raise ConfigError(f"unknown zenoh mode {mode!r}; choose one of {', '.join(MODES)}")
    config = zenoh.Config()
    if security_dir is not None:
        listen = [secure_endpoint(e) for e in listen]
        connect = [secure_endpoint(e) for e in connect]
    else:
        _check_loopback_or_opted_out(role, [*listen, *connect])
    _insert(config, "mode", mode)
    _insert(config, "listen/endpoints", list(listen))
    _insert(config, "connect/endpoints", list(connect))
    _insert(config, "scouting/multicast/enabled", False)
    _insert(config, "scouting/gossip/enabled", False)
    apply_lease(config)  # a frozen (SIGSTOPped) peer is dropped within LEASE_S (issue: <= 1 s)
    if security_dir is None:
        return config
    _check_secure_topology(role, listen, connect, mode)
    me = _identity_of(role, identity, Path(security_dir))
    cert_file, key_file = identity_files(Path(security_dir), me.name)
    _check_private(key_file)
    tls: dict[str, Any] = {
        "root_ca_certificate": str(Path(security_dir) / CA_CERT_FILE),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "connect_certificate": str(cert_file),
        "connect_private_key": str(key_file),
    }
    if listen:
        tls["listen_certificate"] = str(cert_file)
        tls["listen_private_key"] = str(key_file)
    _insert(config, "transport/link/tls", tls)
    _insert(config, "transport/link/protocols", ["tls"])
    if role == "world":
        _insert(config, "access_control", access_control_for(read_identities(Path(security_dir))))
    return config


def access_control_for(identities: Sequence[Identity]) -> dict[str, Any]:
    """The world's access-control list (zenoh 1.x ``access_control`` section), deny by default.

    Each operator identity ``operator-<NAME>`` is bound to its operator name: it may put and hold
    tokens only under ``ambidex/operator/<NAME>/**`` (and learn who subscribes there); every
    operator identity may watch executives' tokens. An operator identity that names no operator
    (a bare ``operator`` from an older ``ambidex certs``) may watch, not publish.

    Args:
        identities: every identity of the security directory; subjects match their
            certificate common names (the identity names).

    Returns:
        The JSON-able ``access_control`` object: rules, subjects by ``cert_common_names``,
        policies binding them.
    """
    executives = [i.name for i in identities if i.role == "executive"]
    operators = [i.name for i in identities if i.role == "operator"]
    rules: list[dict[str, Any]] = [
        {
            "id": "executive_all",
            "permission": "allow",
            "flows": ["ingress", "egress"],
            "messages": list(ALL_MESSAGES),
            "key_exprs": [ALL_KEYS],
        },
        {
            "id": "executive_not_operator",
            "permission": "deny",
            "flows": ["ingress"],
            "messages": ["put", "delete", "liveliness_token"],
            "key_exprs": [OPERATOR_KEYS],
        },
        {
            "id": "operator_watch_executives",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_liveliness_subscriber", "liveliness_query"],
            "key_exprs": [EXECUTIVE_KEYS],
        },
        {
            "id": "operator_see_executive_tokens",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ["liveliness_token", "reply"],
            "key_exprs": [EXECUTIVE_KEYS],
        },
        {
            "id": "operator_ask_world_truth",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_subscriber", "query"],
            "key_exprs": [world_truth_any()],
        },
        {
            "id": "operator_receive_world_truth",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ["put", "reply"],
            "key_exprs": [world_truth_any()],
        },
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    if executives:
        subjects.append({"id": "executives", "cert_common_names": executives})
        policies.append(
            {"rules": ["executive_all", "executive_not_operator"], "subjects": ["executives"]}
        )
    for identity in operators:
        own = [
            "operator_watch_executives",
            "operator_see_executive_tokens",
            "operator_ask_world_truth",
            "operator_receive_world_truth",
        ]
        name = operator_name(identity)
        if name is not None:
            keys = [operator_keys(name)]
            rules.append(
                {
                    "id": f"publish_as_{name}",
                    "permission": "allow",
                    "flows": ["ingress"],
                    "messages": ["put", "liveliness_token"],
                    "key_exprs": keys,
                }
            )
            rules.append(
                {
                    "id": f"subscribers_of_{name}",
                    "permission": "allow",
                    "flows": ["egress"],
                    "messages": ["declare_subscriber", "declare_liveliness_subscriber"],
                    "key_exprs": keys,
                }
            )
            own += [f"publish_as_{name}", f"subscribers_of_{name}"]
        subjects.append({"id": identity, "cert_common_names": [identity]})
        policies.append({"rules": own, "subjects": [identity]})
    used = {rule for policy in policies for rule in policy["rules"]}
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [rule for rule in rules if rule["id"] in used],
        "subjects": subjects,
        "policies": policies,
    }


def operator_keys(name: str) -> str:
    """Every key operator ``name`` may publish on (its events and its liveliness token)."""
    return f"{ROOT}/operator/{check_name(name, 'operator name')}/**"


def secure_endpoint(endpoint: str) -> str:
    """``endpoint`` as TLS: ``tcp/HOST:PORT`` becomes ``tls/HOST:PORT``, ``tls/...`` stays.

    So the default endpoints (``tcp/127.0.0.1:7447``) work unchanged with ``--security``.

    Raises:
        ConfigError: another protocol (udp, ws, quic, ...), which this set-up does not secure.
    """
    if endpoint.startswith("tls/"):
        return endpoint
    if endpoint.startswith("tcp/"):
        return "tls/" + endpoint.removeprefix("tcp/")
    raise ConfigError(
        f"endpoint {endpoint!r} cannot be secured; with security use 'tls/HOST:PORT' "
        f"(or 'tcp/HOST:PORT', which becomes TLS)"
    )


INSECURE_ENV = "AMBIDEX_ZENOH_INSECURE"
"""Set to 1 to allow a plain (unauthenticated) session on a non-loopback endpoint."""


def is_loopback(endpoint: str) -> bool:
    """True when ``endpoint`` (``proto/HOST:PORT``) names 127.0.0.0/8, ::1 or localhost."""
    address = endpoint.split("/", 1)[-1].split("#", 1)[0]
    host = address.rsplit(":", 1)[0].strip("[]") if ":" in address else address
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_loopback_or_opted_out(role: str, endpoints: Sequence[str]) -> None:
    """Security is on by default outside loopback: raise for a plain non-loopback endpoint."""
    outside = [e for e in endpoints if not is_loopback(e)]
    if outside and os.environ.get(INSECURE_ENV) != "1":
        raise ConfigError(
            f"the {role} would use {outside} without security: outside loopback pass "
            f"--security DIR (make one with 'ambidex certs DIR'), or set {INSECURE_ENV}=1 "
            f"to run unauthenticated"
        )


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    config.insert_json5(key, json.dumps(value))


def _check_secure_topology(
    role: str, listen: Sequence[str], connect: Sequence[str], mode: str
) -> None:
    """Raise unless the world is the only listener (a router) and the others are its clients."""
    if role == "world":
        if mode != "router":
            raise ConfigError(
                f"with security the world runs in mode 'router' (it enforces the ACL for every "
                f"link), not {mode!r}"
            )
        if not listen:
            raise ConfigError("with security the world must listen, e.g. ['tls/0.0.0.0:7447']")
        return
    if listen:
        raise ConfigError(
            f"with security a {role} must not listen ({list(listen)}): a second listener lets "
            f"peers link around the world's access control; connect to the world only"
        )
    if mode != "client":
        raise ConfigError(
            f"with security a {role} runs in mode 'client' (linked to the world only), not {mode!r}"
        )
    if not connect:
        raise ConfigError(f"a {role} with security needs the world's endpoint in connect")


def _identity_of(role: str, identity: str | None, security_dir: Path) -> Identity:
    """The identity ``identity`` (default: ``role``) of the directory, checked against ``role``."""
    name = role if identity is None else identity
    known = {i.name: i for i in read_identities(security_dir)}
    if name not in known:
        raise ConfigError(
            f"no identity {name!r} in {security_dir}; known: {', '.join(sorted(known))} "
            f"(add one with 'ambidex certs {security_dir} --operator NAME')"
        )
    if known[name].role != role:
        raise ConfigError(
            f"identity {name!r} in {security_dir} is a {known[name].role}, not a {role}"
        )
    return known[name]


def _check_private(key_file: Path) -> None:
    """Raise if a private key is readable by group or others (like ssh does)."""
    if not key_file.is_file():
        raise ConfigError(f"private key {key_file} is missing; run 'ambidex certs DIR' again")
    if key_file.stat().st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(
            f"private key {key_file} is readable by others; run 'chmod 600 {key_file}'"
        )
