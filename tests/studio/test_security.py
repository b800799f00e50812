"""The server's access rules, each checked over real HTTP and websocket connections to 127.0.0.1."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from taskdsl.studio.security import COOKIE, asset_path
from taskdsl.studio.server import bind_loopback

websockets = pytest.importorskip("websockets")


def get(url: str, headers: dict[str, str] | None = None) -> tuple[int, dict[str, str], bytes]:
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, dict(response.headers), response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def base_of(url: str) -> str:
    return url.split("/?token=")[0]


def test_listens_on_loopback_only():
    sock = bind_loopback(0)
    try:
        assert sock.getsockname()[0] == "127.0.0.1"
    finally:
        sock.close()


def test_request_without_or_with_a_wrong_token_is_refused(served):
    _, url, token = served
    base = base_of(url)
    assert get(base + "/")[0] == 403
    assert get(base + "/api/state")[0] == 403
    assert get(base + "/?token=" + token[:-1] + "x")[0] == 403
    assert get(base + "/assets/studio.js", {"X-Studio-Token": "nope"})[0] == 403


def test_token_opens_the_page_and_its_cookie_carries_it(served):
    _, url, token = served
    status, headers, body = get(url)
    assert status == 200 and b"taskdsl studio" in body
    cookie = headers["set-cookie"]
    assert f"{COOKIE}={token}" in cookie and "HttpOnly" in cookie and "SameSite=strict" in cookie
    assert headers["referrer-policy"] == "no-referrer" and "default-src 'self'" in headers["content-security-policy"]
    assert get(base_of(url) + "/assets/studio.js", {"Cookie": f"{COOKIE}={token}"})[0] == 200
    assert get(base_of(url) + "/api/state", {"X-Studio-Token": token})[0] == 200


def test_other_origins_and_hosts_are_refused(served):
    _, url, token = served
    port = url.split(":")[2].split("/")[0]
    assert get(url, {"Origin": "http://evil.example"})[0] == 403
    assert get(url, {"Origin": f"http://127.0.0.1:{int(port) + 1}"})[0] == 403
    assert get(url, {"Sec-Fetch-Site": "cross-site"})[0] == 403
    assert get(url, {"Origin": f"http://127.0.0.1:{port}"})[0] == 200
    # DNS rebinding: a page of another name resolving to 127.0.0.1 sends its own Host.
    assert get(url, {"Host": f"evil.example:{port}"})[0] == 403


def test_websocket_needs_token_and_origin(served):
    _, url, token = served
    ws = base_of(url).replace("http://", "ws://") + "/ws"
    origin = base_of(url)

    async def frames(uri: str, origin: str) -> dict:
        async with websockets.connect(uri, origin=origin, open_timeout=10) as conn:
            return json.loads(await asyncio.wait_for(conn.recv(), 10))

    message = asyncio.run(frames(f"{ws}?token={token}", origin))
    assert message["type"] == "frames" and "contact_force" in message["frames"][-1]["tasks"]
    for uri, who in ((ws, origin), (f"{ws}?token=wrong", origin), (f"{ws}?token={token}", "http://evil.example")):
        with pytest.raises(websockets.exceptions.InvalidStatus):
            asyncio.run(frames(uri, who))


@pytest.mark.parametrize(
    "path",
    ["../server.py", "..%2Fserver.py", "%2e%2e/%2e%2e/pyproject.toml", "/etc/passwd", "vendor/../../security.py"],
)
def test_no_file_outside_the_assets_is_served(served, path):
    _, url, token = served
    host_port = base_of(url)[7:]
    raw = f"GET /assets/{path} HTTP/1.1\r\nHost: {host_port}\r\nX-Studio-Token: {token}\r\nConnection: close\r\n\r\n"
    host, port = base_of(url)[7:].split(":")
    with socket.create_connection((host, int(port)), timeout=10) as conn:  # unnormalized, as an attacker sends it
        conn.sendall(raw.encode())
        reply = b""
        while chunk := conn.recv(65536):
            reply += chunk
    status = int(reply.split(b" ", 2)[1])
    assert status == 404, reply[:200]


def test_asset_path_refuses_symlinks_leaving_the_folder(tmp_path):
    root = tmp_path / "assets"
    root.mkdir()
    (root / "ok.js").write_text("1")
    secret = tmp_path / "secret.txt"
    secret.write_text("no")
    (root / "link.txt").symlink_to(secret)
    assert asset_path(root, "ok.js") == (root / "ok.js").resolve()
    assert asset_path(root, "link.txt") is None
    assert asset_path(root, "../secret.txt") is None
    assert asset_path(root, "") is None


def _studio_cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(Path(sys.executable).parent / "taskdsl"), "studio", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_cli_prints_the_url_line_and_ctrl_c_exits_130(tmp_path):
    spec = Path(__file__).resolve().parents[2] / "specs" / "table2_point_to_point.yaml"
    proc = _studio_cli(str(spec), "--no-browser", "--paused")
    try:
        line = proc.stdout.readline()
        match = re.fullmatch(r"studio: http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9_-]{43})\n", line)
        assert match, line
        assert get(f"http://127.0.0.1:{match[1]}/api/state", {"X-Studio-Token": match[2]})[0] == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 130
    finally:
        if proc.poll() is None:
            proc.kill()


def test_cli_exit_codes(tmp_path):
    taken = bind_loopback(0)
    try:
        port = str(taken.getsockname()[1])
        spec = str(Path(__file__).resolve().parents[2] / "specs" / "table2_point_to_point.yaml")
        proc = _studio_cli(spec, "--no-browser", "--port", port)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 1 and f"127.0.0.1:{port}" in err, err
    finally:
        taken.close()
    proc = _studio_cli()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "--replay" in err
    proc = _studio_cli("--replay", str(tmp_path), "--no-browser")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "not a simulation output folder" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("taskdsl: 1\nname: bad\nrobot: lwr4\ntasks:\n  - {name: a, type: positon}\n")
    proc = _studio_cli(str(bad), "--no-browser")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and f"{bad}:5:" in err and "positon" in err


def post(url: str, path: str, token: str, body: dict) -> tuple[int, dict]:
    request = urllib.request.Request(
        base_of(url) + path,
        data=json.dumps(body).encode(),
        headers={"X-Studio-Token": token, "Content-Type": "application/json"},
        method="POST",
    )
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def test_save_with_an_error_writes_the_file_and_keeps_the_controller(served):
    studio, url, token = served
    original = studio.editor.read()
    digest = studio.session.state()["digest"]
    broken = original.replace("gain: 0.3", "gain: -3 m")
    try:
        status, reply = post(url, "/api/save", token, {"text": broken})
        assert status == 200 and reply["saved"] and not reply["ok"]
        assert reply["diagnostics"] and all(
            d["text"].startswith(f"{studio.editor.path}:") for d in reply["diagnostics"]
        )
        assert Path(studio.editor.path).read_text() == broken
        assert studio.session.state()["digest"] == digest
    finally:
        studio.editor.save(original)
    assert post(url, "/api/control", token, {"action": "explode"})[0] == 400
    assert post(url, "/api/parameter", token, {"name": "nope", "value": 1})[0] == 400
