"""The LSO display's web server against hostile clients: half-open requests are timed out,
connections are capped (and the cap is logged once, not per refused connection)."""

import json
import socket
import time
import urllib.request

import pytest

pytest.importorskip("aiohttp")

from ship_motion_predictor.display import server as display_server


@pytest.fixture
def serve(monkeypatch):
    """``serve(header_timeout_s, cap)``: a server on an ephemeral port; (server, log lines)."""
    servers = []

    def start(header_timeout_s, cap):
        monkeypatch.setattr(display_server, "HEADER_TIMEOUT_S", header_timeout_s,
                            raising=False)
        monkeypatch.setattr(display_server, "MAX_CONNECTIONS", cap, raising=False)
        logged = []
        srv = display_server.DisplayServer(lambda _t: {"ok": True}, "127.0.0.1", 0, 5.0,
                                           log=logged.append)
        srv.start()
        servers.append(srv)
        return srv, logged

    yield start
    for srv in servers:
        srv.stop()


def half_open(port):
    """A request whose headers never end (slowloris)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.sendall(b"GET /snapshot.json HTTP/1.1\r\nHost: x\r\n")
    return s


def closed_by_server(s, within_s):
    s.settimeout(within_s)
    try:
        return s.recv(100) == b""
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False


def snapshot(port):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/snapshot.json", timeout=5) as r:
        return json.loads(r.read())


def test_half_open_requests_are_timed_out(serve):
    srv, _logged = serve(0.5, 64)
    socks = [half_open(srv.port) for _ in range(5)]
    t0 = time.monotonic()
    try:
        assert all(closed_by_server(s, 5.0) for s in socks)
        assert time.monotonic() - t0 < 4.0
    finally:
        for s in socks:
            s.close()
    assert snapshot(srv.port) == {"ok": True}


def test_connections_capped_and_logged_once(serve):
    srv, logged = serve(3.0, 8)
    socks = [half_open(srv.port) for _ in range(40)]
    try:
        t0 = time.monotonic()
        closed = [closed_by_server(s, 0.05) for s in socks]
        assert time.monotonic() - t0 < 2.5       # all answered before the header timeout
        assert 40 - 8 - 2 <= sum(closed) <= 40 - 8, closed   # the cap is kept open (+2: late)
        assert srv.refused == sum(closed)
        assert len(logged) == 1 and "8 connections open, the cap" in logged[0], logged
    finally:
        for s in socks:
            s.close()
    deadline = time.monotonic() + 5
    while True:  # served again once the half-open ones are gone
        try:
            assert snapshot(srv.port) == {"ok": True}
            break
        except OSError:
            assert time.monotonic() < deadline
            time.sleep(0.1)
