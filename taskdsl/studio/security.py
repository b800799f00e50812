"""The studio's access rules, as ASGI middleware in front of every request and websocket.

1. A token: a request must carry the server's random token (``?token=``, the
   ``X-Studio-Token`` header, or the cookie the page gets when it is opened with the token).
2. The host: the ``Host`` header must name the loopback address the server is bound to
   (``127.0.0.1:P`` or ``localhost:P``): a DNS-rebinding page cannot reach it by another name.
3. The origin: a browser's ``Origin`` (or ``Sec-Fetch-Site: cross-site``) from any other
   site is refused, so another page cannot drive the studio even with a leaked cookie.

Refusals are ``403`` (a websocket is closed before it is accepted). Which files are served
is :func:`asset_path`'s rule.
"""

from __future__ import annotations

import hmac
import secrets
from http.cookies import CookieError, SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

COOKIE = "taskdsl_studio_token"
HEADER = b"x-studio-token"
LOOPBACK = "127.0.0.1"


def new_token() -> str:
    """A random access token (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


def asset_path(root: Path, relative: str) -> Path | None:
    """``root / relative`` if it is a regular file inside ``root`` (symlinks resolved), else None."""
    if not relative or "\x00" in relative or relative.startswith(("/", "\\")):
        return None
    base = root.resolve()
    try:
        candidate = (base / relative).resolve()
    except (OSError, RuntimeError):
        return None
    if not candidate.is_relative_to(base) or not candidate.is_file():
        return None
    return candidate


class AccessGuard:
    """ASGI middleware enforcing the token, host and origin rules on HTTP and websockets."""

    def __init__(self, app: Any, token: str, port: int) -> None:
        self.app = app
        self.token = token
        self.port = port

    def allowed_hosts(self) -> tuple[str, ...]:
        return (f"{LOOPBACK}:{self.port}", f"localhost:{self.port}")

    def allowed_origins(self) -> tuple[str, ...]:
        return tuple(f"http://{host}" for host in self.allowed_hosts())

    def refusal(self, scope: dict[str, Any]) -> str | None:
        """Why the request is refused, or None."""
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        if headers.get("host", "") not in self.allowed_hosts():
            return "wrong host: the studio answers only at its loopback address"
        origin = headers.get("origin")
        if origin is not None and origin not in self.allowed_origins():
            return "cross-origin request refused"
        if headers.get("sec-fetch-site") == "cross-site":
            return "cross-site request refused"
        if not self._has_token(scope, headers):
            return "missing or wrong token: open the URL the studio printed (it ends in ?token=...)"
        return None

    def _has_token(self, scope: dict[str, Any], headers: dict[str, str]) -> bool:
        candidates = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [])
        candidates.append(headers.get(HEADER.decode(), ""))
        cookie = SimpleCookie()
        try:
            cookie.load(headers.get("cookie", ""))
        except CookieError:  # a malformed cookie header is a missing token
            cookie = SimpleCookie()
        if COOKIE in cookie:
            candidates.append(cookie[COOKIE].value)
        expected = self.token.encode()
        return any(hmac.compare_digest(c.encode(), expected) for c in candidates if c)

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        problem = self.refusal(scope)
        if problem is None:
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": problem})
            return
        body = (problem + "\n").encode()
        await send(
            {
                "type": "http.response.start",
                "status": 403,
                "headers": [
                    (b"content-type", b"text/plain; charset=utf-8"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})
