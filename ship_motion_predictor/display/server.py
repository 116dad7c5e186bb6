"""The LSO display's web server: aiohttp in its own thread beside the ROS executor.

Routes: ``/`` the page, ``/static/...`` its files (uPlot vendored under ``static/vendor``),
``/ws`` a WebSocket that pushes one JSON frame (``DisplayState.snapshot``) to every client
``rate_hz`` times per second, ``/snapshot.json`` the current frame once.

Hostile clients: a connection that has not sent a whole request within ``HEADER_TIMEOUT_S`` of
connecting (or of its last response) is closed (aiohttp's keep-alive timer, which starts at the
connection), and at most ``MAX_CONNECTIONS`` are open at once: a connection beyond is closed as
soon as accepted, so half-open requests can neither pile up nor use up the file descriptors.
Reaching the cap is logged once, and again only after the count fell back under half of it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path

from aiohttp import WSMsgType, web

STATIC_DIR = Path(__file__).resolve().parent / "static"
#: seconds a connection may take to send a whole request (and may stay idle between requests)
HEADER_TIMEOUT_S = 10.0
#: connections open at once at most (pages, WebSockets, requests); a page holds one or two
MAX_CONNECTIONS = 128


class _Refused(asyncio.Protocol):
    """A connection over the cap: closed at once."""

    def connection_made(self, transport) -> None:
        transport.abort()


class DisplayServer:
    """``snapshot(wall_s) -> dict`` is called once per frame (from the server thread)."""

    def __init__(self, snapshot: Callable[[float], dict], host: str = "127.0.0.1",
                 port: int = 8765, rate_hz: float = 10.0,
                 log: Callable[[str], None] | None = None):
        self._snapshot = snapshot
        self._log = log or logging.getLogger(__name__).warning
        self.refused = 0  #: connections closed because the cap was reached
        self._at_cap = False
        self._handed_out = 0
        self._server: asyncio.AbstractServer | None = None
        self.host, self.port, self.rate_hz = host, int(port), float(rate_hz)
        self._clients: set[web.WebSocketResponse] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.frames_sent = 0
        self.last_error = ""

    @property
    def clients(self) -> int:
        return len(self._clients)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def start(self, timeout_s: float = 10.0) -> str:
        """Serve in a daemon thread; returns the URL.  Raises OSError if the port is taken."""
        self._thread = threading.Thread(target=self._run, name="lso-display-http", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise OSError(f"web server did not start within {timeout_s:g} s")
        if self._error is not None:
            raise OSError(str(self._error)) from self._error
        return self.url

    def stop(self, timeout_s: float = 5.0) -> None:
        loop = self._loop
        if loop is None or not loop.is_running():
            return
        asyncio.run_coroutine_threadsafe(self._shutdown(), loop)
        if self._thread is not None:
            self._thread.join(timeout_s)

    # ---------------------------------------------------------------- thread
    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._startup())
        except BaseException as exc:  # noqa: BLE001 -- reported to start()
            self._error = exc
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            loop.close()

    async def _startup(self) -> None:
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/snapshot.json", self._snapshot_json)
        app.router.add_static("/static/", STATIC_DIR, show_index=False)
        self._runner = web.AppRunner(app, access_log=None, keepalive_timeout=HEADER_TIMEOUT_S)
        await self._runner.setup()
        self._server = await asyncio.get_running_loop().create_server(
            self._accept, self.host, self.port, reuse_address=True)
        if self.port == 0:  # an ephemeral port: report the one bound
            self.port = self._server.sockets[0].getsockname()[1]
        self._pusher = asyncio.get_running_loop().create_task(self._push())

    def _accept(self) -> asyncio.Protocol:
        """The protocol of a new connection: aiohttp's, or :class:`_Refused` over the cap."""
        server = self._runner.server
        # asyncio accepts a backlog at once and calls this for each before any connection is
        # made (and counted by aiohttp): the ones handed out since the loop last ran count too
        if not self._handed_out:
            asyncio.get_running_loop().call_soon(self._reset_handed_out)
        open_now = len(server.connections) + self._handed_out
        if open_now >= MAX_CONNECTIONS:
            self.refused += 1
            if not self._at_cap:
                self._at_cap = True
                self._log(f"LSO display: {open_now} connections open, the cap: refusing new "
                          "ones until some close")
            return _Refused()
        if self._at_cap and open_now < MAX_CONNECTIONS // 2:
            self._at_cap = False
            self._log(f"LSO display: accepting connections again ({self.refused} refused "
                      "so far)")
        self._handed_out += 1
        return server()

    def _reset_handed_out(self) -> None:
        self._handed_out = 0

    async def _shutdown(self) -> None:
        self._pusher.cancel()
        if self._server is not None:
            self._server.close()
        for ws in list(self._clients):
            await ws.close()
        if self._runner is not None:
            await self._runner.cleanup()
        asyncio.get_running_loop().stop()

    # ---------------------------------------------------------------- routes
    async def _index(self, _request) -> web.FileResponse:
        return web.FileResponse(STATIC_DIR / "index.html",
                                headers={"Cache-Control": "no-cache"})

    async def _snapshot_json(self, _request) -> web.Response:
        return web.json_response(self._snapshot(time.monotonic()))

    async def _websocket(self, request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=5.0)
        await ws.prepare(request)
        self._clients.add(ws)
        try:
            async for msg in ws:  # the page sends nothing; wait for it to close
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            self._clients.discard(ws)
        return ws

    async def _push(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while True:
            next_t += period
            if self._clients:
                try:
                    text = json.dumps(self._snapshot(time.monotonic()), allow_nan=False,
                                      separators=(",", ":"))
                except Exception as exc:  # noqa: BLE001 -- keep serving; reported
                    self.last_error = f"{type(exc).__name__}: {exc}"
                    text = json.dumps({"error": self.last_error})
                sends = [ws.send_str(text) for ws in list(self._clients) if not ws.closed]
                results = await asyncio.gather(*sends, return_exceptions=True)
                self.frames_sent += sum(1 for r in results if r is None)
            await asyncio.sleep(max(0.0, next_t - time.monotonic()))
            if time.monotonic() - next_t > 1.0:  # fell far behind (suspended): resync
                next_t = time.monotonic()
