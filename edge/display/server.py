"""`gesturelink display`: one page, served by uvicorn + Starlette, fed live from the bus by edge.display.feed.

    GET  /                 the page (static files shipped in the package: no CDN, no front-end build)
    GET  /api/config       what does not change: cell, stations, classes and thresholds, the legend, the twin layout
    GET  /api/state        one snapshot of what the display knows now (JSON)
    GET  /api/stream       the same snapshot, push_hz times a second, as server-sent events
    POST /api/keys         {"station": "s1", "key": "2"}: the keyboard fallback, only when it is turned on, and
                           only same-origin, Content-Type application/json, with 'Authorization: Bearer <token>'

    serve(DisplayConfig(port=8050), echo=print)     # until Ctrl-C; prints the URL once it listens

Server-sent events rather than WebSockets: the page only listens (its one input, the keyboard fallback, is a plain
POST), SSE is HTTP that any proxy passes, reconnects by itself, and needs no package beyond Starlette. At most
display.max_streams pages stream at once; each stream ends as soon as the server is asked to stop (Ctrl-C), so a
connected browser never keeps the process up.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import logging
import secrets
import socket
from collections.abc import Callable
from contextlib import ExitStack, asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from edge import vocabulary
from edge.display.config import DisplayConfig
from edge.display.keys import KeyRefused, PageKeyboard
from edge.errors import GesturelinkError

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"
GRACEFUL_S = 2.0  # on Ctrl-C, a connection still open after this is closed: streams end at once, nothing else is long


@dataclass(frozen=True)
class KeyGuard:
    """Who may press the page's keys: a request with this token, for one of these Host names, from a page of them.
    A browser sends a cross-origin POST of text/plain without asking first, and a DNS-rebound name reaches a
    loopback server from any web page: the Origin, Host and Content-Type checks close both; the token, the rest."""

    token: str
    hosts: frozenset[str]

    def refusal(self, request) -> tuple[int, str] | None:
        """(HTTP status, why) for a request that may not press a key, None for one that may."""
        host = request.headers.get("host", "")
        if host not in self.hosts:
            return 403, f"Host {host!r} is not this display's (display.keyboard.hosts)"
        origin = request.headers.get("origin")
        if origin is not None and origin not in {f"{scheme}://{h}" for h in self.hosts for scheme in ("http", "https")}:
            return 403, f"Origin {origin!r}: keys are taken only from this display's own page"
        media = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if media != "application/json":
            return 415, f"Content-Type {media or 'none'!r}: keys are taken as application/json only"
        scheme, _, given = request.headers.get("authorization", "").partition(" ")
        if scheme.lower() != "bearer" or not hmac.compare_digest(given.encode(), self.token.encode()):
            return 401, "no or a wrong token: open the URL the display printed (#token=...) or give it when asked"
        return None


def key_guard(cfg: DisplayConfig, sock: socket.socket) -> KeyGuard:
    """The guard for a display serving on `sock`: the config's token (or a fresh one), the names it answers to."""
    host, port = sock.getsockname()[:2]
    names = {f"[{host}]:{port}" if ":" in host else f"{host}:{port}"}
    addr = ipaddress.ip_address(host)
    if addr.is_loopback or addr.is_unspecified:  # loopback's own names; a LAN name must be listed
        names |= {f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}"}
    token = cfg.keyboard.token.get_secret_value() if cfg.keyboard.token else secrets.token_urlsafe(24)
    return KeyGuard(token, frozenset(names | set(cfg.keyboard.hosts)))


def page_config(cfg: DisplayConfig) -> dict[str, Any]:
    """Everything the page needs once: the cell's stations, the classes and their thresholds, legend and layout."""
    from edge.display.legend import legend
    from edge.display.twin import layout

    ctrl = cfg.controller()
    thresholds, model_id = None, None
    if cfg.model.is_file():
        from edge.model import OnnxModel

        contract = OnnxModel(cfg.model).contract  # the thresholds live in the model file, nowhere else
        thresholds, model_id = contract.thresholds, contract.model_id
    else:
        log.warning("no model at %s: the probability bars show no thresholds", cfg.model)
    return {"cell": cfg.cell, "cobot": ctrl.cobot, "stations": cfg.stations or list(ctrl.robot.stations),
            "classes": list(vocabulary.CLASSES), "thresholds": thresholds, "model_id": model_id,
            "legend": legend(ctrl.grammar), "layout": layout(ctrl.robot), "keyboard": cfg.keyboard.enabled,
            "push_hz": cfg.push_hz, "heartbeat_silent_s": cfg.silent_after_s()}


def make_app(cfg: DisplayConfig, feed, keyboard=None, guard: KeyGuard | None = None,
             closing: Callable[[], bool] = lambda: False):
    """The Starlette app over an open Feed (and the page keyboard with its guard, when on); `closing()` is true
    once the server is stopping: the streams end then."""
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, Response, StreamingResponse
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    static_config = json.dumps(page_config(cfg))

    async def index(request: Request):
        return FileResponse(STATIC / "index.html")

    async def config(request: Request):
        return Response(static_config, media_type="application/json")

    async def state(request: Request):
        return JSONResponse(feed.snapshot())

    live = [0]  # pages streaming now (one event loop: no lock)

    async def stream(request: Request):
        if live[0] >= cfg.max_streams:
            return JSONResponse({"error": f"display: {live[0]} pages stream already, the most it serves "
                                          f"(display.max_streams); close one, or raise the limit"}, status_code=503)
        live[0] += 1

        async def events():
            period = 1.0 / cfg.push_hz
            try:
                while not closing() and not await request.is_disconnected():
                    yield f"data: {json.dumps(feed.snapshot(), separators=(',', ':'))}\n\n"
                    await asyncio.sleep(period)
            finally:
                live[0] -= 1

        return StreamingResponse(events(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})

    def refused(status: int, why: str) -> Response:
        log.warning("page keyboard: refused (%d): %s", status, why)
        return JSONResponse({"error": why, "sent": False}, status_code=status)

    async def keys(request: Request):
        if keyboard is None or guard is None:
            return refused(403, "the keyboard fallback is off (display.keyboard.enabled)")
        refusal = guard.refusal(request)
        if refusal is not None:
            return refused(*refusal)
        try:
            body = await request.json()
            station, key = str(body["station"]), str(body["key"])
        except (ValueError, KeyError, TypeError):
            return refused(400, 'expected {"station": ..., "key": ...}')
        if station not in (cfg.stations or list(cfg.controller().robot.stations)) or len(key) != 1:
            return refused(400, f"station {station!r} / key {key!r}: not this cell's")
        try:
            return JSONResponse(keyboard.press(station, key))
        except KeyRefused as e:
            return refused(e.status, str(e))

    return Starlette(routes=[
        Route("/", index), Route("/favicon.ico", lambda request: Response(status_code=204)),
        Route("/api/config", config), Route("/api/state", state), Route("/api/stream", stream),
        Route("/api/keys", keys, methods=["POST"]), Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ])


def bind(host: str, port: int) -> socket.socket:
    """The listening socket, bound before uvicorn starts, so port 0 becomes a real port we can print."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        family = infos[0][0]
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
    except OSError as e:
        raise GesturelinkError(f"display: cannot listen on {host}:{port}: {e.strerror or e}") from None
    return sock


def url(sock: socket.socket) -> str:
    host, port = sock.getsockname()[:2]
    return f"http://{f'[{host}]' if ':' in host else host}:{port}/"


def serve(cfg: DisplayConfig, echo: Callable[[str], None] = print, stop=None) -> None:
    """Serve the page until Ctrl-C (or `stop` is set); the feed's session and the keyboard's close on return."""
    try:
        import uvicorn
    except ImportError as e:
        raise GesturelinkError(f"the display needs its extra (pip install 'gesturelink[display]'): {e}") from None
    from edge.display.feed import Feed, make_view
    sock = bind(cfg.host, cfg.port)
    with ExitStack() as stack:
        feed = stack.enter_context(Feed(cfg, make_view(cfg)))
        keyboard = stack.enter_context(PageKeyboard(cfg, cfg.controller().cobot)) if cfg.keyboard.enabled else None
        guard = key_guard(cfg, sock) if keyboard else None
        app = make_app(cfg, feed, keyboard, guard, closing=lambda: server.should_exit)
        server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off",
                                               timeout_graceful_shutdown=GRACEFUL_S))
        if stop is not None:
            _watch(stop, server)
        if guard is None:
            echo(f"display: {url(sock)} (cell {cfg.cell}; keyboard fallback off)")
        elif cfg.keyboard.token:
            echo(f"display: {url(sock)} (cell {cfg.cell}; keyboard fallback on: its token is in the config)")
        else:  # in the fragment: a browser never sends it to a server or a proxy's log
            echo(f"display: {url(sock)}#token={guard.token} (cell {cfg.cell}; keyboard fallback on, for this URL)")
        try:
            server.run(sockets=[sock])
        except KeyboardInterrupt:  # uvicorn shuts down on SIGINT, then raises it again: that is our clean stop
            log.info("display interrupted: stopped")


def _watch(stop, server) -> None:
    import threading

    def wait() -> None:
        stop.wait()
        server.should_exit = True

    threading.Thread(target=wait, name="display-stop", daemon=True).start()
