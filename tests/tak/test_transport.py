"""CoT over a TAK Server's streaming connections (issue 14 §2): ``tcp://`` and ``ssl://`` with
a client certificate, against a local server made here (no TAK Server on this machine): the
server reads the events as sent, sees the client certificate the sender was given, and a
server whose certificate the CA did not sign is refused."""

from __future__ import annotations

import shutil
import socket
import ssl
import subprocess
import threading
from pathlib import Path

import pytest

from gateway.tak.transport import CotSender, parse_target

EVENTS = [
    b'<?xml version="1.0"?><event version="2.0" uid="HAWK11" type="a-f-A-M-F-Q"/>',
    b'<?xml version="1.0"?><event version="2.0" uid="HAWK11.spi" type="b-m-p-s-p-i"/>',
]


def _read_all(conn: socket.socket, n: int) -> bytes:
    got = b""
    while len(got) < n:
        chunk = conn.recv(65536)
        if not chunk:
            break
        got += chunk
    return got


def _serve_once(
    srv: socket.socket, n: int, wrap: ssl.SSLContext | None, out: dict[str, object]
) -> None:
    conn, _ = srv.accept()
    conn.settimeout(5)
    try:
        if wrap is not None:
            conn = wrap.wrap_socket(conn, server_side=True)
            out["peer"] = conn.getpeercert()
        out["data"] = _read_all(conn, n)
    except (OSError, ssl.SSLError) as exc:
        out["error"] = exc
    finally:
        conn.close()


def _listen() -> socket.socket:
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(10)
    return srv


def _stream(srv: socket.socket, ctx: ssl.SSLContext | None, sender: CotSender) -> dict:
    """Send EVENTS with ``sender`` to a server on ``srv`` (TLS with ``ctx``) that reads them
    once; what the server saw."""
    out: dict[str, object] = {}
    t = threading.Thread(target=_serve_once, args=(srv, sum(map(len, EVENTS)), ctx, out))
    t.start()
    try:
        for ev in EVENTS:
            sender.send(ev)
    finally:
        sender.close()
        t.join(10)
        srv.close()
    return out


def test_tcp_stream_carries_the_events_in_order() -> None:
    srv = _listen()
    sender = CotSender(parse_target(f"tcp://127.0.0.1:{srv.getsockname()[1]}"))
    out = _stream(srv, None, sender)
    assert out.get("data") == b"".join(EVENTS)
    assert (sender.sent, sender.bytes) == (2, sum(map(len, EVENTS)))


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


def _cert(d: Path, name: str, ca: str, san: str | None) -> None:
    _openssl(
        "req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out", f"{name}.csr",
        "-subj", f"/CN={name}", cwd=d,
    )  # fmt: skip
    ext = d / f"{name}.ext"
    ext.write_text(f"subjectAltName={san}\n" if san else "basicConstraints=CA:FALSE\n")
    _openssl(
        "x509", "-req", "-in", f"{name}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}.key",
        "-CAcreateserial", "-out", f"{name}.pem", "-days", "2", "-extfile", ext.name, cwd=d,
    )  # fmt: skip


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    d = tmp_path_factory.mktemp("pki")
    for ca in ("ca", "other-ca"):
        _openssl(
            "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{ca}.key",
            "-out", f"{ca}.pem", "-days", "2", "-subj", f"/CN={ca}", cwd=d,
        )  # fmt: skip
    _cert(d, "server", "ca", "DNS:localhost,IP:127.0.0.1")
    _cert(d, "rogue", "other-ca", "DNS:localhost,IP:127.0.0.1")
    _cert(d, "tak-client", "ca", None)
    return d


def _server_ctx(d: Path, cert: str) -> ssl.SSLContext:
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.load_cert_chain(d / f"{cert}.pem", d / f"{cert}.key")
    ctx.load_verify_locations(d / "ca.pem")
    ctx.verify_mode = ssl.CERT_REQUIRED  # a TAK Server's streaming port wants a client cert
    return ctx


def _ssl_sender(d: Path, port: int) -> CotSender:
    return CotSender(
        parse_target(f"ssl://127.0.0.1:{port}"),
        certfile=str(d / "tak-client.pem"),
        keyfile=str(d / "tak-client.key"),
        cafile=str(d / "ca.pem"),
    )


def test_ssl_stream_presents_the_client_certificate(pki: Path) -> None:
    srv = _listen()
    out = _stream(srv, _server_ctx(pki, "server"), _ssl_sender(pki, srv.getsockname()[1]))
    assert "error" not in out, out.get("error")
    assert out.get("data") == b"".join(EVENTS)
    peer = out["peer"]
    assert isinstance(peer, dict)
    assert dict(x[0] for x in peer["subject"])["commonName"] == "tak-client"


def test_ssl_refuses_a_server_the_ca_did_not_sign(pki: Path) -> None:
    srv = _listen()
    out: dict[str, object] = {}
    ctx = _server_ctx(pki, "rogue")

    def serve_twice() -> None:  # the sender tries once more after a failed connection
        for _ in range(2):
            _serve_once(srv, 1, ctx, out)

    t = threading.Thread(target=serve_twice, daemon=True)
    t.start()
    sender = _ssl_sender(pki, srv.getsockname()[1])
    try:
        with pytest.raises(ssl.SSLCertVerificationError):
            sender.send(EVENTS[0])
    finally:
        sender.close()
        t.join(10)
        srv.close()
    assert sender.sent == 0 and "data" not in out
