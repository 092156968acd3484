"""The view's HTTP and websocket server: aiohttp in its own thread with its own asyncio loop.

    server = ViewServer(source, host="127.0.0.1", port=0)
    url = server.start()          # http://127.0.0.1:PORT/?token=TOKEN (bound and serving on return)
    server.close()

Routes: ``GET /`` the page, ``GET /static/<file>`` its script and style (from this package),
``GET /api/meta`` (mode, bench, devices, plot groups, replay range), ``GET /api/state`` (the latest
snapshot; a replay takes ``?t=`` in s), ``GET /ws`` (websocket: the snapshot at ``rate_hz``; a replay
answers ``{"t": s}`` messages), ``POST /api/stop`` (the operator stop).

Access: the token is random per server.  ``POST /api/stop`` needs it in the ``X-Vsbench-Token`` header
(compared with ``hmac.compare_digest``); bound to anything but loopback, every request needs it (header,
or the cookie set when the page is opened with ``?token=``).  Requests whose Host is not this server's
loopback address (DNS rebinding) and websocket or stop requests from another Origin get 403.

A source provides ``meta() -> dict``, ``state(t: float | None) -> dict | None``, ``box`` (a
``SnapshotBox`` streamed on /ws, or None for a replay) and ``stop() -> dict`` (blocking; None when the
source cannot stop anything, e.g. a replay).

Slow clients: each websocket has at most one frame in flight; while it is being written, newer snapshots
replace older ones and are counted in ``frames_dropped`` (a client that stops reading costs one buffer
and nothing else; the host only ever writes the box).
"""
from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import secrets
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

STATIC_DIR = Path(__file__).with_name("static")
STATIC_FILES = {"view.js": "application/javascript", "view.css": "text/css"}
TOKEN_HEADER = "X-Vsbench-Token"
TOKEN_COOKIE = "vsbench_token"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def dumps(snapshot) -> str:
    return json.dumps(snapshot, separators=(",", ":"), allow_nan=False)


class ViewServer:
    def __init__(self, source, *, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 rate_hz: float = 20.0, token_everywhere: bool | None = None) -> None:
        if not 1.0 <= rate_hz <= 60.0:
            raise ValueError(f"ViewServer: rate_hz {rate_hz} outside [1, 60]")
        self.source, self.host, self.port = source, host, int(port)
        self.token = token or secrets.token_urlsafe(24)
        self.period_s = 1.0 / rate_hz
        self.token_everywhere = (not is_loopback(host)) if token_everywhere is None else token_everywhere
        self.frames_sent = 0
        self.frames_dropped = 0
        self.stops = 0
        self.clients = 0
        self._cache: tuple[int, str] = (-1, "")
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._runner = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._state_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vsbench-view-state")

    # -- life cycle ----------------------------------------------------------------------------
    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/?token={self.token}"

    def start(self, timeout_s: float = 10.0) -> str:
        self._thread = threading.Thread(target=self._serve, name="vsbench-view-server", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise RuntimeError(f"view server did not start within {timeout_s:g} s")
        if self._error is not None:
            raise self._error
        return self.url

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        asyncio.set_event_loop(loop)
        try:
            loop.run_until_complete(self._start_site())
        except BaseException as exc:  # e.g. the port is taken: reported by start()
            self._error = exc
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            loop.run_until_complete(self._runner.cleanup())
            left = asyncio.all_tasks(loop)          # handlers of clients that never read (cancelled above)
            for task in left:
                task.cancel()
            loop.run_until_complete(asyncio.gather(*left, return_exceptions=True))
            loop.close()

    async def _start_site(self) -> None:
        from aiohttp import web

        @web.middleware
        async def guard(request, handler):
            return await self._guard(request, handler)

        app = web.Application(middlewares=[guard])
        app.router.add_get("/", self._page)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/api/meta", self._meta)
        app.router.add_get("/api/state", self._state)
        app.router.add_post("/api/stop", self._stop)
        app.router.add_get("/ws", self._ws)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=0.5)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        self.port = self._runner.addresses[0][1]

    def close(self) -> None:
        if self._loop is not None and self._thread is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)
        self._state_pool.shutdown(wait=False, cancel_futures=True)

    # -- access --------------------------------------------------------------------------------
    def _token_ok(self, given: str | None) -> bool:
        return given is not None and hmac.compare_digest(given.encode(), self.token.encode())

    def _same_origin(self, request) -> bool:
        origin = request.headers.get("Origin")
        return origin is None or origin == f"http://{request.host}"

    def _host_ok(self, request) -> bool:
        if self.token_everywhere:
            return True            # beyond loopback the token guards every request
        name = request.host.rsplit(":", 1)[0] if not request.host.endswith("]") else request.host
        return name.strip("[]") in ("127.0.0.1", "localhost", "::1")

    def _forbidden(self, text: str):
        from aiohttp import web

        return web.json_response({"error": text}, status=403)

    async def _guard(self, request, handler):
        """Every request: the Host must be this server's (loopback bind), the token when bound beyond it."""
        if not self._host_ok(request):
            return self._forbidden(f"host {request.host!r} is not this server")
        if self.token_everywhere:
            given = request.headers.get(TOKEN_HEADER) or request.cookies.get(TOKEN_COOKIE)
            if request.path == "/" and given is None:
                given = request.query.get("token")
            if not self._token_ok(given):
                return self._forbidden("token required")
        return await handler(request)

    # -- handlers ------------------------------------------------------------------------------
    async def _page(self, request):
        from aiohttp import web

        resp = web.Response(text=(STATIC_DIR / "index.html").read_text(encoding="utf-8"),
                            content_type="text/html", headers={"Cache-Control": "no-store"})
        if self.token_everywhere and self._token_ok(request.query.get("token")):
            resp.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="Strict")
        return resp

    async def _static(self, request):
        from aiohttp import web

        name = request.match_info["name"]
        if name not in STATIC_FILES:
            raise web.HTTPNotFound()
        return web.Response(body=(STATIC_DIR / name).read_bytes(), content_type=STATIC_FILES[name],
                            headers={"Cache-Control": "no-store"})

    async def _meta(self, request):
        from aiohttp import web

        return web.Response(text=dumps(self.source.meta()), content_type="application/json")

    async def _state(self, request):
        from aiohttp import web

        t = None
        if "t" in request.query:
            try:
                t = float(request.query["t"])
            except ValueError:
                return web.json_response({"error": f"t={request.query['t']!r} is not a number"}, status=400)
        snap = await self._source_state(t)
        if snap is None:
            return web.json_response({"error": "no state yet"}, status=503)
        return web.Response(text=self._text(snap), content_type="application/json")

    async def _source_state(self, t):
        """``source.state(t)`` off the event loop (a replay solves the model; a run may wait for a fresh
        snapshot), one call at a time (the model is not shared between threads)."""
        return await asyncio.get_running_loop().run_in_executor(self._state_pool, self.source.state, t)

    def _text(self, snap: dict) -> str:
        seq = snap.get("seq")
        if seq is not None and self._cache[0] == seq:
            return self._cache[1]
        text = dumps(snap)
        if seq is not None:
            self._cache = (seq, text)
        return text

    async def _stop(self, request):
        from aiohttp import web

        if not self._same_origin(request):
            return self._forbidden("stop from another origin")
        if not self._token_ok(request.headers.get(TOKEN_HEADER)):
            return self._forbidden(f"stop needs the token in the {TOKEN_HEADER} header")
        if getattr(self.source, "stop", None) is None:
            return web.json_response({"error": "this view cannot stop anything (a replay)"}, status=409)
        self.stops += 1
        result = await asyncio.get_running_loop().run_in_executor(None, self.source.stop)
        return web.json_response(result, status=200 if result.get("ok") else 504)

    async def _ws(self, request):
        from aiohttp import WSMsgType, web

        if not self._same_origin(request):
            return self._forbidden("websocket from another origin")
        ws = web.WebSocketResponse(max_msg_size=1 << 16)
        await ws.prepare(request)
        self.clients += 1
        box = getattr(self.source, "box", None)
        reader = asyncio.ensure_future(ws.receive())
        pending: asyncio.Future | None = None
        last = None
        try:
            while not ws.closed:
                if reader.done():
                    msg = reader.result()
                    if msg.type in (WSMsgType.CLOSE, WSMsgType.CLOSING, WSMsgType.CLOSED, WSMsgType.ERROR):
                        break
                    if msg.type == WSMsgType.TEXT and box is None:     # a replay: {"t": s} -> the state then
                        try:
                            t = float(json.loads(msg.data)["t"])
                        except (ValueError, KeyError, TypeError):
                            t = None
                        snap = await self._source_state(t)
                        if snap is not None and (pending is None or pending.done()):
                            pending = asyncio.ensure_future(ws.send_str(dumps(snap)))
                    reader = asyncio.ensure_future(ws.receive())
                if box is not None:
                    seq, snap = box.latest()
                    if snap is not None and seq != last:
                        if pending is not None and not pending.done():
                            self.frames_dropped += 1          # the client has not taken the last one yet
                        else:
                            if pending is not None and pending.exception() is not None:
                                break
                            pending = asyncio.ensure_future(ws.send_str(self._text(snap)))
                            self.frames_sent += 1
                            last = seq
                await asyncio.wait([reader], timeout=self.period_s)
        finally:
            self.clients -= 1
            for task in (reader, pending):
                if task is not None and not task.done():
                    task.cancel()
            if not ws.closed:
                try:
                    await asyncio.wait_for(ws.close(), 1.0)
                except (asyncio.TimeoutError, Exception):
                    pass
        return ws
