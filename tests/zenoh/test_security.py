"""Security: certificates, mutual TLS, the world's access-control list, refusals, the bypass.

Network tests run real processes on 127.0.0.1: a stand-in world (``security_world.py``, the
world's ``config_for`` and keys) and client probes (``security_probe.py``) with each kind of
credential. Every process is stopped in a ``finally``; every wait has a timeout.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from ambidex.errors import ConfigError
from drivers.zenoh.certificates import (
    CA_CERT_FILE,
    identity_files,
    make_certificates,
    read_identities,
)
from drivers.zenoh.refusals import LinkRefusal, Refusal, RefusalParser
from drivers.zenoh.security import access_control_for, config_for
from tests.zenoh.processes import free_port, subprocess_env

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
WORLD_SCRIPT = HERE / "security_world.py"
PROBE_SCRIPT = HERE / "security_probe.py"
PROCESS_TIMEOUT_S = 15.0
ARM_QUERIES = ("open", "cmd", "step")


class Process:
    """A subprocess whose stdout and stderr lines are collected by threads, waitable on."""

    def __init__(self, args: Sequence[str]) -> None:
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self._changed = threading.Condition()
        self.popen = subprocess.Popen(
            [sys.executable, *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=subprocess_env(pythonpath=True),
            cwd=REPO,
        )
        self._readers = [
            threading.Thread(target=self._read, args=(self.popen.stdout, self.stdout), daemon=True),
            threading.Thread(target=self._read, args=(self.popen.stderr, self.stderr), daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    def _read(self, stream: Any, lines: list[str]) -> None:
        for line in stream:
            with self._changed:
                lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def json_lines(self) -> list[dict[str, Any]]:
        """The stdout lines that are JSON objects (zenoh's own log lines are skipped)."""
        out = []
        for line in list(self.stdout):
            if line.startswith("{"):
                out.append(json.loads(line))
        return out

    def wait_for(self, predicate: Callable[[Process], bool], timeout_s: float, what: str) -> None:
        """Wait until ``predicate(self)`` holds; fail naming ``what`` and the output so far."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while not predicate(self):
                remaining = deadline - time.monotonic()
                if remaining <= 0 or (self.popen.poll() is not None and not predicate(self)):
                    if predicate(self):
                        return
                    pytest.fail(
                        f"timed out waiting for {what}; stdout={self.stdout[-20:]} "
                        f"stderr={self.stderr[-20:]}"
                    )
                self._changed.wait(min(remaining, 0.1))

    def stop(self) -> None:
        """Close stdin (the scripts end on EOF), then terminate, then kill."""
        if self.popen.poll() is None:
            try:
                assert self.popen.stdin is not None
                self.popen.stdin.close()
                self.popen.wait(timeout=3.0)
            except (subprocess.TimeoutExpired, BrokenPipeError, OSError):
                self.popen.terminate()
                try:
                    self.popen.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    self.popen.kill()
                    self.popen.wait(timeout=2.0)
        for reader in self._readers:
            reader.join(timeout=2.0)


def _run_probe(security_dir: Path, port: int, *flags: str) -> dict[str, Any]:
    """Run one probe to its end; its last JSON line."""
    result = subprocess.run(
        [
            sys.executable,
            str(PROBE_SCRIPT),
            "--security",
            str(security_dir),
            "--port",
            str(port),
            *flags,
        ],
        capture_output=True,
        text=True,
        env=subprocess_env(pythonpath=True),
        cwd=REPO,
        timeout=PROCESS_TIMEOUT_S,
        check=False,
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    if result.returncode != 0 or not lines:
        pytest.fail(f"probe {flags} failed: rc={result.returncode} stderr={result.stderr[-2000:]}")
    return json.loads(lines[-1])


@pytest.fixture(scope="module")
def security_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("security") / "certs"
    make_certificates(directory, operators=["alice", "bob"])
    return directory


@pytest.fixture(scope="module")
def foreign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("foreign") / "certs"
    make_certificates(directory)
    return directory


@pytest.fixture(scope="module")
def world(security_dir: Path) -> Iterator[tuple[Process, int]]:
    """The stand-in world listening on a free TLS port; stopped after the module."""
    process: Process | None = None
    try:
        for _attempt in range(3):
            port = free_port()
            process = Process(
                [str(WORLD_SCRIPT), "--security", str(security_dir), "--port", str(port)]
            )
            process.wait_for(
                lambda p: any(j.get("ready") for j in p.json_lines()) or p.popen.poll() is not None,
                PROCESS_TIMEOUT_S,
                "the world to open",
            )
            if process.popen.poll() is None:
                break
            process.stop()
        assert process is not None and process.popen.poll() is None, "world did not start"
        yield process, port
    finally:
        if process is not None:
            process.stop()


def _received(world: Process, marker: str) -> list[str]:
    """Keys the world's handlers got with ``marker`` in the payload."""
    return [j["key"] for j in world.json_lines() if "got" in j and marker in j.get("payload", "")]


def _refusals(world: Process) -> list[str]:
    return [line for line in world.stderr if line.startswith("world: refused")]


def test_make_certificates_signs_each_identity_and_keeps_keys_private(
    security_dir: Path,
) -> None:
    ca = x509.load_pem_x509_certificate((security_dir / CA_CERT_FILE).read_bytes())
    names = [i.name for i in read_identities(security_dir)]
    assert names == ["executive", "world", "operator-alice", "operator-bob"]
    for name in names:
        cert_file, key_file = identity_files(security_dir, name)
        cert = x509.load_pem_x509_certificate(cert_file.read_bytes())
        cert.verify_directly_issued_by(ca)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        assert key_file.stat().st_mode & 0o777 == 0o600
    assert (security_dir / "ca.key").stat().st_mode & 0o777 == 0o600
    world_cert = x509.load_pem_x509_certificate(
        identity_files(security_dir, "world")[0].read_bytes()
    )
    sans = world_cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert sans.get_values_for_type(x509.DNSName) == ["localhost"]
    assert [str(ip) for ip in sans.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]


def test_make_certificates_refuses_to_replace_a_ca(security_dir: Path) -> None:
    with pytest.raises(ConfigError, match="refusing to replace a CA"):
        make_certificates(security_dir)


def test_certs_command_writes_a_directory(tmp_path: Path) -> None:
    from executive.cli import main

    assert main(["certs", str(tmp_path / "c"), "--operator", "bob", "--host", "robot.lan"]) == 0
    assert [i.name for i in read_identities(tmp_path / "c")][-1] == "operator-bob"
    assert main(["certs", str(tmp_path / "c")]) == 2


@pytest.mark.parametrize(
    ("role", "listen", "connect", "mode", "match"),
    [
        ("executive", ["tls/127.0.0.1:7447"], [], "peer", "must not listen"),
        ("operator", [], ["tls/127.0.0.1:7447"], "peer", "mode 'client'"),
        ("world", ["tls/127.0.0.1:7447"], [], "peer", "mode 'router'"),
        ("world", ["udp/127.0.0.1:7447"], [], "router", "cannot be secured"),
        ("executive", [], [], "client", "needs the world's endpoint"),
    ],
)
def test_config_for_refuses_topologies_that_let_peers_bypass_the_world(
    security_dir: Path,
    role: str,
    listen: list[str],
    connect: list[str],
    mode: str,
    match: str,
) -> None:
    with pytest.raises(ConfigError, match=match):
        config_for(role, security_dir, listen=listen, connect=connect, mode=mode)


def test_config_for_checks_the_identity_and_its_key(security_dir: Path, tmp_path: Path) -> None:
    endpoint = ["tls/127.0.0.1:7447"]
    with pytest.raises(ConfigError, match="no identity 'operator-carol'"):
        config_for(
            "operator", security_dir, connect=endpoint, mode="client", identity="operator-carol"
        )
    with pytest.raises(ConfigError, match="is a world, not a operator"):
        config_for("operator", security_dir, connect=endpoint, mode="client", identity="world")
    with pytest.raises(ConfigError, match="not a security directory"):
        config_for("executive", tmp_path, connect=endpoint, mode="client")
    loose = tmp_path / "loose"
    make_certificates(loose)
    identity_files(loose, "executive")[1].chmod(0o644)
    with pytest.raises(ConfigError, match="chmod 600"):
        config_for("executive", loose, connect=endpoint, mode="client")


def test_config_for_with_security_turns_tcp_endpoints_into_tls(security_dir: Path) -> None:
    config = json.loads(
        str(config_for("executive", security_dir, connect=["tcp/10.0.0.2:7447"], mode="client"))
    )
    assert config["connect"]["endpoints"] == ["tls/10.0.0.2:7447"]
    assert config["transport"]["link"]["protocols"] == ["tls"]


@pytest.mark.parametrize(
    "endpoint", ["tcp/192.168.1.10:7447", "tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/robot.lan:7447"]
)
def test_security_is_on_by_default_outside_loopback(
    endpoint: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("AMBIDEX_ZENOH_INSECURE", raising=False)
    with pytest.raises(ConfigError, match="without security"):
        config_for("world", None, listen=[endpoint], mode="peer")
    monkeypatch.setenv("AMBIDEX_ZENOH_INSECURE", "1")
    config_for("world", None, listen=[endpoint], mode="peer")


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "tcp/localhost:7447", "tcp/[::1]:7447"])
def test_loopback_needs_no_security(endpoint: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("AMBIDEX_ZENOH_INSECURE", raising=False)
    config_for("executive", None, connect=[endpoint])


def test_config_for_without_security_turns_scouting_off() -> None:
    config = json.loads(str(config_for("executive", None, connect=["tcp/127.0.0.1:7447"])))
    assert config["scouting"]["multicast"]["enabled"] is False
    assert config["scouting"]["gossip"]["enabled"] is False
    assert config["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]


def test_world_acl_denies_by_default_and_binds_each_operator_identity_to_its_name(
    security_dir: Path,
) -> None:
    from drivers.zenoh.certificates import Identity

    acl = access_control_for([*read_identities(security_dir), Identity("operator", "operator")])
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    subjects = {s["id"]: s["cert_common_names"] for s in acl["subjects"]}
    assert subjects == {
        "executives": ["executive"],
        "operator-alice": ["operator-alice"],
        "operator-bob": ["operator-bob"],
        "operator": ["operator"],
    }
    rules = {r["id"]: r for r in acl["rules"]}
    assert rules["publish_as_alice"]["key_exprs"] == ["ambidex/operator/alice/**"]
    assert rules["publish_as_alice"]["messages"] == ["put", "liveliness_token"]
    assert rules["publish_as_bob"]["key_exprs"] == ["ambidex/operator/bob/**"]
    policies = {p["subjects"][0]: set(p["rules"]) for p in acl["policies"]}
    assert "publish_as_alice" in policies["operator-alice"]
    assert "publish_as_bob" not in policies["operator-alice"]
    assert not any(r.startswith("publish_as_") for r in policies["operator"])  # names no one
    assert rules["executive_not_operator"]["permission"] == "deny"
    world_config = json.loads(
        str(config_for("world", security_dir, listen=["tls/127.0.0.1:7447"], mode="router"))
    )
    assert world_config["access_control"]["default_permission"] == "deny"
    assert world_config["transport"]["link"]["tls"]["enable_mtls"] is True


ACL_LINES = [  # captured from zenoh 1.10 (TRACE, access_control), ANSI colours kept
    "\x1b[2m2026-12-17T06:11:35.542224Z\x1b[0m \x1b[35mTRACE\x1b[0m rx-1 ThreadId(13) "
    "zenoh::net::routing::interceptor::access_control: ACL (ingress): caching permissions for "
    "`ambidex/a/left/state` ...",
    "2026-12-17T06:11:35.542247Z TRACE rx-1 ThreadId(13) "
    "zenoh::net::routing::interceptor::access_control: 66c3 on Interface(lo)+"
    "CertCommonName(operator)+Transport(Tls)+66c3 is unauthorized to Query (ingress) on "
    "ambidex/a/left/state",
    "2026-12-17T06:11:35.542463Z TRACE rx-0 ThreadId(12) "
    "zenoh::net::routing::interceptor::access_control: Using cached result: 66c3 is "
    "unauthorized to Declare Subscriber (ingress) on ambidex/a/left/state",
    "2026-12-17T06:11:36.042880Z TRACE rx-1 ThreadId(13) "
    "zenoh::net::routing::interceptor::access_control: 66c3 on Interface(lo)+"
    "CertCommonName(operator)+Transport(Tls)+66c3 is unauthorized to Query (ingress) on "
    "ambidex/a/left/open",
    "2026-12-17T06:11:36.043366Z TRACE rx-1 ThreadId(13) "
    "zenoh::net::routing::interceptor::access_control: 66c3 on Interface(lo)+"
    "CertCommonName(operator)+Transport(Tls)+66c3 is authorized to Put (ingress) on "
    "ambidex/operator/demo/events",
    "2026-12-17T06:14:08.180482Z  WARN acc-0 ThreadId(05) zenoh_link_tls::unicast: peer sent no "
    "certificates. Hint: increase the system open file limit.",
    "2026-12-17T06:14:08.2Z  INFO main ThreadId(01) zenoh::net::runtime: Using ZID: 1234",
]


def test_refusal_parser_reports_attempts_not_cache_fills() -> None:
    parser = RefusalParser()
    found = [r for r in (parser.feed(line) for line in ACL_LINES) if r is not None]
    assert found == [
        Refusal("66c3", "operator", "Declare Subscriber", "ingress", "ambidex/a/left/state"),
        Refusal("66c3", "operator", "Query", "ingress", "ambidex/a/left/open"),
        LinkRefusal("peer sent no certificates."),
    ]
    assert found[1].describe() == "refused operator (66c3) Query (ingress) on ambidex/a/left/open"


@pytest.mark.parametrize(
    ("flags", "logged"),
    [
        (["--no-cert"], "peer sent no certificates"),
        (["--plain"], "refused a TLS link"),
        (["--role", "executive", "--foreign", "FOREIGN"], "invalid peer certificate"),
    ],
    ids=["tls-without-certificate", "plain-tcp", "certificate-of-another-ca"],
)
def test_a_process_without_a_valid_certificate_cannot_connect(
    world: tuple[Process, int],
    security_dir: Path,
    foreign_dir: Path,
    flags: list[str],
    logged: str,
) -> None:
    process, port = world
    flags = [str(foreign_dir) if f == "FOREIGN" else f for f in flags]
    before = len(_refusals(process))
    result = _run_probe(security_dir, port, *flags)
    assert result["connected"] is False
    assert "Unable to connect" in result["error"]
    process.wait_for(
        lambda p: any(logged in line for line in _refusals(p)[before:]),
        5.0,
        f"the world to log '{logged}'",
    )


def test_the_executive_identity_opens_commands_steps_and_reads_state(
    world: tuple[Process, int], security_dir: Path
) -> None:
    process, port = world
    result = _run_probe(security_dir, port, "--role", "executive", "--marker", "exec-1")
    assert result["connected"] is True
    assert result["replies"] == {"info": 1, "open": 1, "cmd": 1, "step": 1, "camera": 1}
    assert "ambidex/a/left/state" in result["received"]
    process.wait_for(
        lambda p: (
            {"ambidex/a/left/session/s1/setpoint", "ambidex/a/keepalive"}
            <= set(_received(p, "exec-1"))
        ),
        5.0,
        "the world to take the executive's setpoint and keep-alive",
    )
    assert "ambidex/a/left/open" in _received(process, "exec-1")


@pytest.mark.parametrize("name", ["alice", "bob"])
def test_an_operator_identity_publishes_events_but_cannot_command_or_read_an_arm(
    world: tuple[Process, int], security_dir: Path, name: str
) -> None:
    process, port = world
    identity, marker = f"operator-{name}", f"op-{name}"
    result = _run_probe(
        security_dir, port, "--role", "operator", "--identity", identity, "--marker", marker,
        "--publish-as", name,
    )  # fmt: skip
    assert result["connected"] is True
    assert result["replies"] == {"info": 0, "open": 0, "cmd": 0, "step": 0, "camera": 0}
    assert result["received"] == [], "an operator read what the ACL does not grant"
    events = f"ambidex/operator/{name}/events"
    process.wait_for(
        lambda p: events in _received(p, marker), 5.0, "the world to receive the operator's event"
    )
    assert _received(process, marker) == [events]
    process.wait_for(
        lambda p: any(
            f"refused {identity} (" in line and "Query (ingress) on ambidex/a/left/open" in line
            for line in _refusals(p)
        ),
        5.0,
        f"the world to log the refusal of {identity}'s open",
    )
    mine = [line for line in _refusals(process) if f"refused {identity} (" in line]
    for denied in (
        "Declare Subscriber (ingress) on ambidex/**",
        "Query (ingress) on ambidex/a/left/session/s1/cmd",
        "Query (ingress) on ambidex/a/step",
        "Put (ingress) on ambidex/a/left/session/s1/setpoint",
        "Put (ingress) on ambidex/a/left/state",
    ):
        assert any(denied in line for line in mine), f"no refusal logged for {denied}"
    assert not any(f"on {events}" in line for line in mine), "its own events were refused"


def test_an_operator_identity_cannot_publish_under_another_operators_name(
    world: tuple[Process, int], security_dir: Path
) -> None:
    """Identities are bound to names: operator-alice may publish as alice only. As bob (another
    identity's name) and as eve (nobody's) her events and liveliness tokens are refused and the
    refusals logged; bob's own events still go through."""
    process, port = world
    for name in ("bob", "eve"):
        marker = f"alice-as-{name}"
        result = _run_probe(
            security_dir, port, "--role", "operator", "--identity", "operator-alice",
            "--marker", marker, "--publish-as", name,
        )  # fmt: skip
        assert result["connected"] is True
        process.wait_for(
            lambda p, n=name: any(
                "refused operator-alice (" in line
                and f"Put (ingress) on ambidex/operator/{n}/events" in line
                for line in _refusals(p)
            ),
            5.0,
            f"the world to log the refusal of operator-alice's event as {name}",
        )
        assert _received(process, marker) == [], f"alice's event as {name} went through"
        assert any(
            "refused operator-alice (" in line and f"on ambidex/operator/{name}/alive" in line
            for line in _refusals(process)
        ), f"no refusal logged for alice's token as {name}"
    result = _run_probe(
        security_dir, port, "--role", "operator", "--identity", "operator-bob",
        "--marker", "bob-as-bob", "--publish-as", "bob",
    )  # fmt: skip
    process.wait_for(
        lambda p: _received(p, "bob-as-bob") == ["ambidex/operator/bob/events"],
        5.0,
        "the world to receive bob's own event",
    )


def test_the_executive_cannot_publish_as_an_operator(
    world: tuple[Process, int], security_dir: Path
) -> None:
    process, port = world
    _run_probe(security_dir, port, "--role", "executive", "--marker", "exec-2")
    process.wait_for(
        lambda p: any(
            "refused executive (" in line
            and "Put (ingress) on ambidex/operator/probe/events" in line
            for line in _refusals(p)
        ),
        5.0,
        "the world to refuse the executive's operator event",
    )
    assert "ambidex/operator/probe/events" not in _received(process, "exec-2")


def _serving_executive(security_dir: Path, port: int, *flags: str) -> Process:
    executive = Process(
        [
            str(PROBE_SCRIPT),
            "--security",
            str(security_dir),
            "--port",
            str(port),
            "--role",
            "executive",
            "--serve",
            *flags,
        ]
    )
    executive.wait_for(
        lambda p: any(j.get("ready") or j.get("connected") is False for j in p.json_lines()),
        PROCESS_TIMEOUT_S,
        "the executive to subscribe",
    )
    return executive


def _executive_got(executive: Process, key: str, marker: str) -> bool:
    return any(
        j.get("key") == key and marker in j.get("payload", "") for j in executive.json_lines()
    )


def test_an_operator_peer_with_gossip_cannot_reach_the_executive_around_the_world(
    world: tuple[Process, int], security_dir: Path
) -> None:
    """The measured bypass: peers that link to each other skip a router's ACL. Here the
    executive listens nowhere and the world gossips no addresses, so a rogue operator in peer
    mode with gossip on and its own listener still only reaches the world, which refuses it."""
    _process, port = world
    executive = _serving_executive(security_dir, port)
    try:
        executive.wait_for(
            lambda p: any(j.get("key") == "ambidex/a/left/state" for j in p.json_lines()),
            5.0,
            "the executive to read state through the world",
        )
        rogue = _run_probe(
            security_dir,
            port,
            "--role",
            "operator",
            "--identity",
            "operator-alice",
            "--publish-as",
            "alice",
            "--gossip",
            "--peer-listen",
            str(free_port()),
            "--marker",
            "rogue-1",
        )
        assert rogue["connected"] is True
        executive.wait_for(
            lambda p: _executive_got(p, "ambidex/operator/alice/events", "rogue-1"),
            5.0,
            "the rogue's (allowed) operator event at the executive",
        )
        assert not _executive_got(executive, "ambidex/a/left/state", "rogue-1"), (
            "a forged arm state from an operator reached the executive"
        )
        assert rogue["executives"] == ["ambidex/executive/serving/alive"]
        tokens = {j["token"] for j in executive.json_lines() if "token" in j}
        assert "ambidex/operator/alice/alive" in tokens
        assert "ambidex/executive/rogue-1/alive" not in tokens, "an operator posed as executive"
        assert rogue["replies"]["open"] == 0
    finally:
        executive.stop()


def test_a_listening_executive_would_be_bypassed_which_is_why_config_for_forbids_it(
    world: tuple[Process, int], security_dir: Path
) -> None:
    """Control for the test above, the bypass itself: an executive that also listens (peer
    mode, showing the world's certificate as a careless set-up copying the world's TLS files
    would) lets an operator link to it directly; the operator's forged state reaches it, and
    its open/cmd/step queries are routed on to the world over the executive's own link, where
    the ACL sees the executive's name and lets them through."""
    process, port = world
    direct_port = free_port()
    executive = _serving_executive(
        security_dir, port, "--peer-listen", str(direct_port), "--listen-as", "world"
    )
    try:
        rogue = _run_probe(
            security_dir, direct_port, "--role", "operator", "--identity", "operator-alice",
            "--marker", "rogue-2",
        )  # fmt: skip
        assert rogue["connected"] is True
        assert all(rogue["replies"][name] == 1 for name in ARM_QUERIES), rogue["replies"]
        executive.wait_for(
            lambda p: _executive_got(p, "ambidex/a/left/state", "rogue-2"),
            5.0,
            "the forged state over the direct link",
        )
        assert "ambidex/a/left/open" in _received(process, "rogue-2")
    finally:
        executive.stop()
    with pytest.raises(ConfigError, match="link around the world's access control"):
        config_for(
            "executive",
            security_dir,
            listen=[f"tls/127.0.0.1:{direct_port}"],
            connect=[f"tls/127.0.0.1:{port}"],
            mode="peer",
        )


def test_an_executive_certificate_cannot_serve_tls_so_an_operator_cannot_link_to_it(
    world: tuple[Process, int], security_dir: Path
) -> None:
    """Second line of defence: only the world's certificate carries the server-auth usage, so
    an executive that listens with its own identity takes no links, even without name checks."""
    _process, port = world
    direct_port = free_port()
    executive = _serving_executive(security_dir, port, "--peer-listen", str(direct_port))
    try:
        rogue = _run_probe(
            security_dir,
            direct_port,
            "--role",
            "operator",
            "--identity",
            "operator-alice",
            "--no-verify-name",
            "--marker",
            "rogue-3",
        )
        assert rogue["connected"] is False
    finally:
        executive.stop()


def test_the_real_world_server_refuses_an_operator_and_serves_the_executive(
    security_dir: Path,
) -> None:
    """``ambidex serve torso_dual_arm --security``: the same ACL on the real keys of the real
    server (arms torso, left, right, both)."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"  # becomes tls/ with --security
    world = Process(
        [
            "-m",
            "executive.cli",
            "serve",
            "torso_dual_arm",
            "--name",
            "a",
            "--listen",
            endpoint,
            "--security",
            str(security_dir),
        ]
    )
    try:
        world.wait_for(
            lambda p: (
                any(line.startswith("serving world a") for line in p.stdout)
                or p.popen.poll() is not None
            ),
            60.0,  # a fresh process imports for 4 CPU-s; at load 19 on 2 cores 25 s ran out
            "ambidex serve to open",
        )
        assert world.popen.poll() is None, world.stderr[-20:]
        operator = _run_probe(
            security_dir, port, "--role", "operator", "--identity", "operator-alice",
            "--marker", "real-op", "--publish-as", "alice",
        )  # fmt: skip
        assert operator["connected"] is True
        assert operator["replies"] == {"info": 0, "open": 0, "cmd": 0, "step": 0, "camera": 0}
        assert operator["received"] == []
        executive = _run_probe(security_dir, port, "--role", "executive", "--marker", "real-ex")
        assert executive["replies"]["info"] == 1 and executive["replies"]["open"] == 1
        assert executive["replies"]["step"] == 1  # lock-step: state is published after steps
        world.wait_for(
            lambda p: any(
                line.startswith("world a: refused operator-alice (")
                and "Query (ingress) on ambidex/a/left/open" in line
                for line in p.stderr
            ),
            5.0,
            "ambidex serve to log the operator's refused open",
        )
    finally:
        world.stop()
