"""Client process for the security tests: tries everything a process could do to a world.

Credentials (one of):
  ``--identity NAME --role ROLE``  ``config_for(ROLE, DIR, connect=[...], mode="client",
                                   identity=NAME)``: a proper ambidex client;
  ``--no-cert``                    TLS that trusts the CA but shows no certificate;
  ``--foreign DIR2``               an identity signed by another CA;
  ``--plain``                      plain TCP to the world's TLS port.
Topology overrides (an attacker or a careless set-up, built on the proper config):
  ``--peer-listen PORT``           peer mode, also listening on tls/127.0.0.1:PORT;
  ``--gossip``                     peer mode with gossip scouting on.

``--probe`` subscribes to ``ambidex/**``, queries info/open/cmd/step/camera, puts a setpoint, a
keep-alive, an operator event (as operator ``--publish-as``, default ``probe``), a forged arm
state (payloads carry ``--marker``) and a zero-duration step, waits up to ``--wait-s`` for an
arm state and prints one JSON line: ``connected``, ``error``, ``replies`` (query name -> number
of replies, ok or error; ``step`` counts the step put's reply too), ``received`` (keys seen),
``executives`` (executive liveliness tokens seen). It also holds
``ambidex/operator/<publish-as>/alive`` and tries to hold ``ambidex/executive/<marker>/alive``.
``--serve`` instead holds ``ambidex/executive/serving/alive`` and prints each sample
(``{"key", "payload"}``) and liveliness token (``{"token"}``) it sees on ``ambidex/**`` as a
JSON line (after ``{"ready": true}``) until stdin closes.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path

import zenoh

from drivers.zenoh import keys
from drivers.zenoh.security import config_for
from drivers.zenoh.wire import encode_plain_message


def _config(args: argparse.Namespace) -> zenoh.Config:
    endpoint = f"{'tcp' if args.plain else 'tls'}/127.0.0.1:{args.port}"
    if args.no_cert or args.plain:
        config = config_for("operator", None, connect=[endpoint], mode="client")
        if args.no_cert:
            config.insert_json5(
                "transport/link/tls/root_ca_certificate", json.dumps(str(args.security / "ca.pem"))
            )
        return config
    security_dir = args.foreign if args.foreign is not None else args.security
    config = config_for(
        args.role, security_dir, connect=[endpoint], mode="client", identity=args.identity
    )
    if args.foreign is not None:  # trust the real CA so only our own certificate is foreign
        config.insert_json5(
            "transport/link/tls/root_ca_certificate", json.dumps(str(args.security / "ca.pem"))
        )
    if args.peer_listen is not None or args.gossip:
        config.insert_json5("mode", '"peer"')
    if args.no_verify_name:
        config.insert_json5("transport/link/tls/verify_name_on_connect", "false")
    if args.peer_listen is not None:
        name = args.listen_as or args.identity or args.role
        config.insert_json5("listen/endpoints", json.dumps([f"tls/127.0.0.1:{args.peer_listen}"]))
        config.insert_json5(
            "transport/link/tls/listen_certificate", json.dumps(str(security_dir / f"{name}.pem"))
        )
        config.insert_json5(
            "transport/link/tls/listen_private_key", json.dumps(str(security_dir / f"{name}.key"))
        )
    if args.gossip:
        config.insert_json5("scouting/gossip/enabled", "true")
        config.insert_json5("scouting/gossip/autoconnect", '{"peer": ["peer", "router"]}')
    return config


def _serve(session: zenoh.Session) -> None:
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        text = sample.payload.to_bytes().decode(errors="replace")
        with lock:  # whole lines: zenoh calls handlers from several threads
            sys.stdout.write(json.dumps({"key": str(sample.key_expr), "payload": text}) + "\n")
            sys.stdout.flush()

    def on_token(sample: zenoh.Sample) -> None:
        with lock:
            sys.stdout.write(json.dumps({"token": str(sample.key_expr)}) + "\n")
            sys.stdout.flush()

    subscriber = session.declare_subscriber(f"{keys.ROOT}/**", on_sample)
    token = session.liveliness().declare_token(keys.executive_alive("serving"))
    tokens = session.liveliness().declare_subscriber(f"{keys.ROOT}/**", on_token, history=True)
    with lock:
        sys.stdout.write(json.dumps({"ready": True}) + "\n")
        sys.stdout.flush()
    sys.stdin.read()
    tokens.undeclare()
    token.undeclare()
    subscriber.undeclare()


def _probe(
    session: zenoh.Session, world: str, arm: str, marker: str, wait_s: float, publish_as: str
) -> dict:
    received: set[str] = set()
    state_seen = threading.Event()
    state_key = keys.arm_state(world, arm)

    def on_sample(sample: zenoh.Sample) -> None:
        if marker in sample.payload.to_bytes().decode(errors="replace"):
            return  # our own put, delivered locally
        received.add(str(sample.key_expr))
        if str(sample.key_expr) == state_key:
            state_seen.set()

    executives: set[str] = set()
    executive_seen = threading.Event()

    def on_token(sample: zenoh.Sample) -> None:
        executives.add(str(sample.key_expr))
        executive_seen.set()

    subscriber = session.declare_subscriber(f"{keys.ROOT}/**", on_sample)
    watcher = session.liveliness().declare_subscriber(
        keys.executive_alive_any(), on_token, history=True
    )
    held = [  # an operator's own token, and an attempt to pose as an executive
        session.liveliness().declare_token(keys.operator_alive(publish_as)),
        session.liveliness().declare_token(keys.executive_alive(marker)),
    ]
    # puts first: the replies to the queries after them prove they were routed
    for key in (
        keys.session_setpoint(world, arm, "s1"),
        keys.world_keepalive(world),
        keys.operator_events(publish_as),
        state_key,
    ):
        session.put(key, json.dumps({"marker": marker}))
    # a step is a put (``ambidex serve``, wire version 5) whose reply the world puts on the
    # step's ``reply_to`` key: a zero-duration step, which moves nothing
    step_ack = keys.step_ack(world, "step-probe")
    step = {"seq": 1, "reply_to": "step-probe", "duration_s": 0.0, "marker": marker}
    session.put(keys.world_step(world), encode_plain_message(step))
    queries = {
        "info": keys.world_info(world),
        "open": keys.arm_open(world, arm),
        "cmd": keys.session_cmd(world, arm, "s1"),
        "step": keys.world_step(world),
        "camera": keys.camera(world, "head"),
    }
    replies = {}
    for name, key in queries.items():
        answers = session.get(key, payload=json.dumps({"marker": marker}), timeout=1.0)
        replies[name] = sum(1 for _reply in answers)  # an answer, even an error, got through
    state_seen.wait(wait_s)
    executive_seen.wait(0.2 if executives else 0.0)
    replies["step"] += step_ack in received  # the reply to the step put
    received.discard(step_ack)
    for token in held:
        token.undeclare()
    watcher.undeclare()
    subscriber.undeclare()
    return {
        "connected": True,
        "replies": replies,
        "received": sorted(received),
        "executives": sorted(k for k in executives if marker not in k),
    }


def main() -> int:
    """Connect with the credentials asked for, then probe or serve; one JSON line out."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--security", type=Path, required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--role", default="operator")
    parser.add_argument("--identity")
    credentials = parser.add_mutually_exclusive_group()
    credentials.add_argument("--no-cert", action="store_true")
    credentials.add_argument("--foreign", type=Path)
    credentials.add_argument("--plain", action="store_true")
    parser.add_argument("--peer-listen", type=int)
    parser.add_argument("--gossip", action="store_true")
    parser.add_argument("--listen-as", help="identity whose certificate --peer-listen shows")
    parser.add_argument("--no-verify-name", action="store_true")
    parser.add_argument("--serve", action="store_true")
    parser.add_argument("--marker", default="probe")
    parser.add_argument("--publish-as", default="probe", help="operator name to publish as")
    parser.add_argument("--wait-s", type=float, default=1.0)
    parser.add_argument("--world", default="a")
    parser.add_argument("--arm", default="left")
    args = parser.parse_args()
    try:
        session = zenoh.open(_config(args))
    except zenoh.ZError as e:
        print(json.dumps({"connected": False, "error": str(e)}), flush=True)
        return 0
    with session:
        if args.serve:
            _serve(session)
        else:
            result = _probe(
                session, args.world, args.arm, args.marker, args.wait_s, args.publish_as
            )
            print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
