"""The studio's web server: a Starlette app behind :class:`~taskdsl.studio.security.AccessGuard`,
served by uvicorn on 127.0.0.1.

Routes (every one needs the token):

- ``GET /``: the page; ``GET /assets/...``: its files (the package's ``assets`` folder only);
- ``GET /api/describe``: tasks, levels, controls, the scene's geoms, the spec's text;
- ``GET /api/state``: the run as the server sees it (time, parameters, last frame, pacing);
- ``POST /api/control`` (play, pause, step, reset, push), ``POST /api/parameter``;
- ``POST /api/check`` (the editor's text, unsaved) and ``POST /api/save`` (write, compile, swap);
- ``WS /ws``: the live frames, batched, as they are produced (50 per simulated second);
- replay: ``GET /api/replay?t=`` (the frame at a time of the log).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import uvicorn
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from taskdsl.errors import TaskdslError
from taskdsl.studio.editor import SpecEditor, diagnostic_json
from taskdsl.studio.security import COOKIE, LOOPBACK, AccessGuard, asset_path

ASSETS = Path(__file__).resolve().parent / "assets"
#: How long the websocket waits for a frame before it checks the connection again.
FRAME_WAIT = 0.5
_MAX_BODY = 2_000_000
#: The page loads nothing from elsewhere (CSP), sends its URL (with the token) to no one
#: (Referrer-Policy) and is not cached.
PAGE_HEADERS = {
    "Cache-Control": "no-store",
    "Content-Security-Policy": "default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
}


@dataclass
class Studio:
    """What the server serves: a live session with its editor, or a replay."""

    session: Any = None  # LiveSession
    editor: SpecEditor | None = None
    replay: Any = None  # Replay
    robot: Any = None


def _json_error(message: str, status: int = 400) -> JSONResponse:
    return JSONResponse({"ok": False, "error": message}, status_code=status)


async def _body(request: Request) -> dict[str, Any]:
    raw = await request.body()
    if len(raw) > _MAX_BODY:
        raise ValueError(f"request body over {_MAX_BODY} bytes")
    data = json.loads(raw or b"{}")
    if not isinstance(data, dict):
        raise ValueError("the request body must be a JSON object")
    return data


def build_app(studio: Studio, token: str, port: int) -> AccessGuard:
    """The ASGI application: the routes behind the access guard."""

    async def index(request: Request) -> Response:
        response = FileResponse(ASSETS / "index.html", headers=PAGE_HEADERS)
        # The page's own requests (scripts, API, websocket) then carry the token as a cookie
        # that no other site's page sends (SameSite=Strict) and no script reads (HttpOnly).
        response.set_cookie(COOKIE, token, httponly=True, samesite="strict", path="/")
        return response

    async def assets(request: Request) -> Response:
        path = asset_path(ASSETS, request.path_params["path"])
        if path is None:
            return Response("not found\n", status_code=404, media_type="text/plain")
        return FileResponse(path)

    async def describe(request: Request) -> Response:
        if studio.replay is not None:
            return JSONResponse({"mode": "replay", **studio.replay.describe()})
        info = await run_in_threadpool(studio.session.describe)
        editor = studio.editor
        text = editor.read() if editor is not None else ""
        return JSONResponse({"mode": "live", "path": editor.path if editor else "", "text": text, **info})

    async def state(request: Request) -> Response:
        if studio.session is None:
            return _json_error("no live simulation in replay mode", 404)
        return JSONResponse(studio.session.state())

    async def control(request: Request) -> Response:
        if studio.session is None:
            return _json_error("no live simulation in replay mode", 404)
        try:
            data = await _body(request)
        except ValueError as exc:
            return _json_error(str(exc))
        action = data.get("action")
        session = studio.session
        actions = {
            "play": lambda: session.play(True),
            "pause": lambda: session.play(False),
            "step": session.step_once,
            "reset": session.reset,
            "push": lambda: session.push(int(data.get("index", 0))),
        }
        if action not in actions:
            return _json_error(f"unknown action {action!r}; available: {', '.join(actions)}")
        done = actions[action]()
        await run_in_threadpool(done.wait, 5.0)
        return JSONResponse({"ok": True})

    async def parameter(request: Request) -> Response:
        if studio.session is None:
            return _json_error("no live simulation in replay mode", 404)
        try:
            data = await _body(request)
            index = data.get("index")
            done = studio.session.set_parameter(
                str(data["name"]), None if index is None else int(index), float(data["value"])
            )
        except (KeyError, ValueError, TypeError) as exc:
            return _json_error(f"bad parameter change: {exc}")
        await run_in_threadpool(done.wait, 5.0)
        return JSONResponse({"ok": True})

    async def check(request: Request) -> Response:
        if studio.editor is None:
            return _json_error("no editor in replay mode", 404)
        try:
            text = str((await _body(request))["text"])
        except (KeyError, ValueError) as exc:
            return _json_error(f"bad request: {exc}")
        checked = await run_in_threadpool(studio.editor.check, text)
        return JSONResponse(
            {"ok": checked.spec is not None, "diagnostics": [diagnostic_json(d) for d in checked.diagnostics]}
        )

    async def save(request: Request) -> Response:
        editor, session = studio.editor, studio.session
        if editor is None or session is None:
            return _json_error("no editor in replay mode", 404)
        try:
            text = str((await _body(request))["text"])
        except (KeyError, ValueError) as exc:
            return _json_error(f"bad request: {exc}")
        await run_in_threadpool(editor.save, text)
        checked = await run_in_threadpool(editor.check, text)
        if checked.spec is None:
            return JSONResponse(
                {"ok": False, "saved": True, "diagnostics": [diagnostic_json(d) for d in checked.diagnostics]}
            )
        try:
            controller = await run_in_threadpool(editor.build, checked.spec, text)
        except TaskdslError as exc:
            return JSONResponse({"ok": False, "saved": True, "diagnostics": [], "error": str(exc)})
        await run_in_threadpool(session.swap(checked.spec, controller).wait, 5.0)
        if session.swap_error:
            return JSONResponse({"ok": False, "saved": True, "diagnostics": [], "error": session.swap_error})
        return JSONResponse({"ok": True, "saved": True, "digest": controller.manifest["spec_digest"]})

    async def replay_frame(request: Request) -> Response:
        if studio.replay is None:
            return _json_error("not in replay mode", 404)
        try:
            t = float(request.query_params.get("t", "0"))
        except ValueError:
            return _json_error("t must be a number of seconds")
        return JSONResponse(studio.replay.frame(t))

    async def frames(websocket: WebSocket) -> None:
        await websocket.accept()
        session = studio.session
        if session is None:
            await websocket.close()
            return
        seq = 0
        receiver = asyncio.ensure_future(websocket.receive())
        try:
            while True:
                batch = await run_in_threadpool(session.frames_after, seq, FRAME_WAIT)
                if receiver.done():
                    message = receiver.result()
                    if message["type"] == "websocket.disconnect":
                        return
                    receiver = asyncio.ensure_future(websocket.receive())
                if batch:
                    seq = batch[-1].seq
                    await websocket.send_json({"type": "frames", "frames": [f.data for f in batch]})
        except (WebSocketDisconnect, RuntimeError):
            return
        finally:
            receiver.cancel()

    routes = [
        Route("/", index),
        Route("/assets/{path:path}", assets),
        Route("/api/describe", describe),
        Route("/api/state", state),
        Route("/api/control", control, methods=["POST"]),
        Route("/api/parameter", parameter, methods=["POST"]),
        Route("/api/check", check, methods=["POST"]),
        Route("/api/save", save, methods=["POST"]),
        Route("/api/replay", replay_frame),
        WebSocketRoute("/ws", frames),
    ]
    return AccessGuard(Starlette(routes=routes), token, port)


def bind_loopback(port: int) -> socket.socket:
    """A listening TCP socket on 127.0.0.1 (``port`` 0: a free one).

    Raises:
        OSError: the port is taken (the message names it).
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind((LOOPBACK, port))
    except OSError as exc:
        sock.close()
        raise OSError(exc.errno, f"cannot listen on {LOOPBACK}:{port}: {exc.strerror}") from None
    sock.listen(64)
    return sock


def url_of(port: int, token: str) -> str:
    return f"http://{LOOPBACK}:{port}/?token={token}"


def make_server(studio: Studio, token: str, sock: socket.socket) -> uvicorn.Server:
    port = sock.getsockname()[1]
    config = uvicorn.Config(build_app(studio, token, port), log_level="warning", ws="websockets-sansio", lifespan="off")
    return uvicorn.Server(config)


@contextlib.contextmanager
def serving_in_thread(studio: Studio, token: str, port: int = 0) -> Iterator[str]:
    """Serves ``studio`` from a background thread; yields its URL (for tests and benchmarks)."""
    sock = bind_loopback(port)
    server = make_server(studio, token, sock)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        while not server.started and thread.is_alive():
            threading.Event().wait(0.02)
        yield url_of(sock.getsockname()[1], token)
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()
