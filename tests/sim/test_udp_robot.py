"""taskdsl serve and the generated rt_client: the Table II arm over UDP on loopback, in real time.

The server runs as `python -m taskdsl serve` (its own process, as a user runs it), the client
is the C program of the compile output built with its documented command. The fake robots
and clients here are plain Python sockets speaking the protocol of
taskdsl/codegen/udp_protocol.py; all traffic goes to 127.0.0.1.
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taskdsl.codegen import udp_protocol as wire
from taskdsl.errors import SpecError
from taskdsl.sim.udp_robot import parse_udp_address

SPECS = Path(__file__).resolve().parents[2] / "specs"
TABLE2 = SPECS / "table2_point_to_point.yaml"
FORCE_TOL = 0.1  # N, as tests/sim/test_experiments.py
#: Missed deadlines allowed in the real-time run (issue 15.6: at most 1 % on this machine).
MAX_MISSED = 0.01
RUN_SECONDS = 8.0  # Table II comes to rest after about 5-6 s


def start_server(out: Path, *extra: str) -> tuple[subprocess.Popen, int, list[str]]:
    """`taskdsl serve` on 127.0.0.1 (a free port); returns the process, its port, its output so far."""
    command = [sys.executable, "-m", "taskdsl", "serve", str(TABLE2), "--udp", "127.0.0.1:0", "--out", str(out)]
    proc = subprocess.Popen([*command, *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    seen = b""
    until = time.monotonic() + 240  # the compile of a cold cache
    while time.monotonic() < until:
        readable, _, _ = select.select([fd], [], [], 1.0)
        if not readable:
            if proc.poll() is not None:
                break
            continue
        chunk = os.read(fd, 4096)  # unbuffered: a buffered readline could hide the line select waits for
        if not chunk:
            break
        seen += chunk
        found = re.search(rb"^listening on 127\.0\.0\.1:(\d+)$", seen, re.MULTILINE)
        if found:
            return proc, int(found.group(1)), [seen.decode()]
    proc.kill()
    pytest.fail("the server did not start:\n" + seen.decode())


def finish(proc: subprocess.Popen, lines: list[str], timeout: float = 60) -> str:
    out, _ = proc.communicate(timeout=timeout)
    return "".join(lines) + out.decode()


def report_value(text: str, key: str) -> str:
    found = re.search(rf"^{re.escape(key)}: (.*)$", text, re.MULTILINE)
    assert found, f"no '{key}' in\n{text}"
    return found.group(1)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """The serve folder (its controller compiled once by a first server run) and the built client."""
    out = tmp_path_factory.mktemp("serve") / "table2"
    proc, port, lines = start_server(out, "--wait", "0.5")
    text = finish(proc, lines)
    assert proc.returncode == 6 and "no client greeted the robot within 0.5 s" in text, text
    controller = out / "controller"
    manifest = json.loads((controller / "manifest.json").read_text())
    subprocess.run(manifest["rt_client_build"], shell=True, cwd=controller, check=True)
    return out, controller / "rt_client", manifest


# --- the address rule --------------------------------------------------------------------------


def test_loopback_addresses_are_accepted():
    assert parse_udp_address("127.0.0.1:30200") == ("127.0.0.1", 30200)
    assert parse_udp_address("127.0.0.5:0") == ("127.0.0.5", 0)


@pytest.mark.parametrize("text", ["0.0.0.0:30200", "192.168.1.10:30200", "8.8.8.8:1"])
def test_remote_addresses_need_allow_remote(text):
    with pytest.raises(SpecError) as caught:
        parse_udp_address(text)
    message = str(caught.value)
    assert message.startswith("--udp: ") and "not a loopback address" in message and "--allow-remote" in message
    assert parse_udp_address(text, allow_remote=True)[0] == text.split(":")[0]


@pytest.mark.parametrize(
    "text, expected",
    [("127.0.0.1", "HOST:PORT"), ("localhost:30200", "IPv4"), ("127.0.0.1:70000", "0..65535"), (":5", "HOST:PORT")],
)
def test_bad_addresses_are_located_errors(text, expected):
    with pytest.raises(SpecError, match=expected):
        parse_udp_address(text)


def test_the_command_refuses_a_remote_address_before_anything(tmp_path):
    out = tmp_path / "never"
    result = subprocess.run(
        [sys.executable, "-m", "taskdsl", "serve", str(TABLE2), "--udp", "0.0.0.0:0", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("--udp: 0.0.0.0 is not a loopback address") and "Traceback" not in result.stderr
    assert not out.exists()


# --- the real-time run -------------------------------------------------------------------------


def test_rt_client_drives_the_arm_into_table2_behaviour_in_real_time(served, capsys):
    """Server and client for RUN_SECONDS on loopback: the force ends within its bounds, the
    client misses at most MAX_MISSED of its deadlines, the server's MCAP log reads back."""
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, client, _ = served
    proc, port, lines = start_server(out, "--duration", str(RUN_SECONDS), "--mcap")
    run = subprocess.run([str(client), "127.0.0.1", str(port)], capture_output=True, text=True, timeout=60)
    server_text = finish(proc, lines)
    assert run.returncode == 0, run.stdout + run.stderr
    assert proc.returncode == 0, server_text
    c = run.stdout
    assert report_value(c, "end") == "the robot ended the run"
    steps, periods = int(report_value(c, "steps")), int(report_value(c, "periods"))
    misses = int(report_value(c, "deadline misses").split()[0])
    assert steps > 0.8 * RUN_SECONDS * 500, c
    assert misses <= MAX_MISSED * periods, c
    statuses = dict(item.split("=") for item in report_value(c, "statuses").split())
    assert set(statuses) <= {"0", "-7"}, statuses  # no failed level, no non-finite anything
    assert report_value(c, "malformed datagrams dropped") == "0"
    assert report_value(c, "held position") == "no"
    # The controller's own estimate and the robot's measurement of the contact force agree on Table II.
    estimate = float(report_value(c, "task contact_force"))
    assert 5.0 - FORCE_TOL <= estimate <= 10.0 + FORCE_TOL, c
    assert report_value(server_text, "end") == "duration reached"
    assert report_value(server_text, "malformed datagrams dropped") == "0"
    fx = float(report_value(server_text, "final wrench (N, Nm)").split()[0])
    assert 5.0 - FORCE_TOL <= fx <= 10.0 + FORCE_TOL, server_text

    # The robot's log: the last 0.3 s of /tool_wrench within the bounds, the client's task values logged.
    t, wrench, q, sigma = [], [], [], []
    with open(out / "serve.mcap", "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == "/tool_wrench":
                t.append(message.log_time * 1e-9)
                wrench.append(decoded.wrench.force.x)
            elif channel.topic == "/joint_states":
                q.append(list(decoded.position))
            elif channel.topic == "/tasks/contact_force/value":
                sigma.append(decoded.data[0])
    t_end = max(t)
    settled = np.asarray(wrench)[np.asarray(t) >= t_end - 0.3]
    assert settled.min() >= 5.0 - FORCE_TOL and settled.max() <= 10.0 + FORCE_TOL, (settled.min(), settled.max())
    assert len(q) == int(report_value(server_text, "steps")) and len(q[0]) == 7
    assert 5.0 - FORCE_TOL <= sigma[-1] <= 10.0 + FORCE_TOL
    with capsys.disabled():  # the figures, for the README and the issue (pytest -s shows them too)
        wanted = ("scheduling", "memory", "steps", "periods", "deadline misses", "wake-up latency us")
        shown = [line for line in c.splitlines() if line.split(":")[0] in wanted or line.startswith("worst")]
        shown += [
            line for line in server_text.splitlines() if line.startswith(("round trip", "tick lateness", "scheduling"))
        ]
        print("\n" + "\n".join(shown))


# --- bad input at the robot --------------------------------------------------------------------


def _socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s


def _hello(digest: str, n: int = 7, rows: int = 14) -> bytes:
    return wire.header(wire.HELLO, 0) + wire.HELLO_BODY.pack(digest.encode(), n, rows)


def test_the_robot_refuses_other_specs_drops_bad_datagrams_and_holds_when_the_client_goes_silent(served):
    out, _, manifest = served
    proc, port, lines = start_server(out, "--duration", "30", "--timeout", "0.2")
    robot = ("127.0.0.1", port)
    try:
        with _socket() as other, _socket() as client:
            # A client for another spec (another digest) is refused, with the reason.
            other.sendto(_hello("0" * 64), robot)
            data, _ = other.recvfrom(wire.MAX_DATAGRAM)
            assert wire.HEADER.unpack_from(data)[2] == wire.REFUSE
            assert b"a client for another spec" in data
            # So is one with the right digest but other sizes.
            other.sendto(_hello(manifest["spec_digest"], rows=3), robot)
            data, _ = other.recvfrom(wire.MAX_DATAGRAM)
            assert wire.HEADER.unpack_from(data)[2] == wire.REFUSE and b"the robot has 7 and 14" in data

            client.sendto(_hello(manifest["spec_digest"]), robot)
            data, _ = client.recvfrom(wire.MAX_DATAGRAM)
            assert wire.HEADER.unpack_from(data)[2] == wire.WELCOME
            assert wire.WELCOME_BODY.unpack_from(data, wire.HEADER.size) == (7, 14, 0.002)
            state, _ = client.recvfrom(wire.MAX_DATAGRAM)
            assert len(state) == wire.state_size(7) and wire.HEADER.unpack_from(state)[2] == wire.STATE
            seq = wire.HEADER.unpack_from(state)[3]
            q = np.frombuffer(state, "<f8", 7, wire.HEADER.size + 8)
            good = wire.header(wire.COMMAND, seq) + struct.pack("<iI", 0, 0) + q.tobytes() + bytes(8 * 14)
            bad = [
                b"",  # empty
                b"TDS",  # shorter than a header
                good[:-1],  # one byte short
                good + b"\0",  # one byte long
                b"XXXX" + good[4:],  # wrong magic
                good[:4] + struct.pack("<H", 9) + good[6:],  # wrong version
                good[:6] + struct.pack("<H", 99) + good[8:],  # unknown kind
                bytes(60000),  # far too long
            ]
            for datagram in bad:
                client.sendto(datagram, robot)
            # A second, well-formed client is not the robot's client: foreign.
            other.sendto(good, robot)
            # Non-finite q_v is not applied.
            client.sendto(good[: wire.HEADER.size + 8] + np.full(7, np.nan).tobytes() + bytes(8 * 14), robot)
            client.sendto(good, robot)  # then one good command, and silence
        text = finish(proc, lines)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, text  # ClientSilent
    assert re.search(r"end: client silent for 200 ms at t = [\d.]+ s: position held", text), text
    assert report_value(text, "malformed datagrams dropped") == str(len(bad))
    assert report_value(text, "foreign datagrams dropped") == "1"
    assert report_value(text, "non-finite commands rejected") == "1"
    assert report_value(text, "clients refused") == "2"
    assert report_value(text, "commands") == "1"
    assert report_value(text, "held position") == "yes"
    assert "Traceback" not in text
    # Held where it was: the arm at rest near the commanded q (it never moved from q0).
    assert int(report_value(text, "steps")) < 30 * 500


# --- bad input at the client -------------------------------------------------------------------


def _fake_robot_session(client_path: Path, behave, prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """Runs the client (after the command ``prefix``) against a Python robot whose
    ``behave(sock, client_addr, hello)`` answers it."""
    with _socket() as robot:
        port = robot.getsockname()[1]
        proc = subprocess.Popen(
            [*prefix, str(client_path), "127.0.0.1", str(port), "10", "50"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        try:
            hello, address = robot.recvfrom(wire.MAX_DATAGRAM)
            behave(robot, address, hello)
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out.decode(), err.decode())


def test_rt_client_greets_with_its_digest_and_stops_when_refused(served):
    _, client, manifest = served
    seen = {}

    def refuse(robot, address, hello):
        seen["hello"] = hello
        reason = wire.REFUSE_BODY.pack(b"a client for another spec")
        robot.sendto(wire.header(wire.REFUSE, 0) + reason, address)

    result = _fake_robot_session(client, refuse)
    hello = seen["hello"]
    assert len(hello) == wire.HEADER.size + wire.HELLO_BODY.size
    assert wire.HELLO_BODY.unpack_from(hello, wire.HEADER.size) == (manifest["spec_digest"].encode(), 7, 14)
    assert result.returncode == 2, result
    assert "end: refused by the robot: a client for another spec" in result.stdout


def test_rt_client_says_when_it_may_not_use_sched_fifo_or_mlockall(served):
    """Without CAP_SYS_NICE and CAP_IPC_LOCK and with no lockable memory, the client runs
    under the normal scheduler and says so (here it is only refused, which is enough)."""
    if shutil.which("setpriv") is None or shutil.which("prlimit") is None:
        pytest.skip("needs setpriv and prlimit (util-linux)")
    _, client, _ = served
    drop = ("-sys_nice", "-ipc_lock")
    prefix = ("setpriv", "--bounding-set", ",".join(drop), "--inh-caps", ",".join(drop), "prlimit", "--memlock=0:0")

    def refuse(robot, address, hello):
        robot.sendto(wire.header(wire.REFUSE, 0) + wire.REFUSE_BODY.pack(b"busy"), address)

    result = _fake_robot_session(client, refuse, prefix)
    assert result.returncode == 2, result
    assert "scheduling: SCHED_OTHER (SCHED_FIFO not permitted: Operation not permitted)" in result.stdout
    assert re.search(r"^memory: not locked \(mlockall not permitted: .+\)$", result.stdout, re.MULTILINE)


def test_rt_client_drops_bad_datagrams_and_holds_position_when_the_robot_goes_silent(served):
    _, client, _ = served
    q = np.radians([44, -31, 34, 49, 78, 71, -105])
    answers = []

    def few_states_then_silence(robot, address, hello):
        robot.sendto(wire.header(wire.WELCOME, 0) + wire.WELCOME_BODY.pack(7, 14, 0.002), address)
        for k in range(20):
            state = wire.header(wire.STATE, k) + np.concatenate(([k * 0.002], q, np.zeros(7))).astype("<f8").tobytes()
            robot.sendto(state, address)
            robot.sendto(state[:-8], address)  # a short STATE
            robot.sendto(b"TDSL" + bytes(200), address)  # version 0, kind 0
            time.sleep(0.002)
        robot.settimeout(1.0)
        try:
            while True:
                answers.append(robot.recvfrom(wire.MAX_DATAGRAM)[0])
        except TimeoutError:
            pass

    result = _fake_robot_session(client, few_states_then_silence)
    text = result.stdout
    assert result.returncode == 1, text + result.stderr
    assert report_value(text, "end").startswith("timeout: no state from the robot, position held")
    assert report_value(text, "held position") == "yes"
    assert int(report_value(text, "malformed datagrams dropped")) == 40
    commands = [a for a in answers if wire.HEADER.unpack_from(a)[2] == wire.COMMAND]
    assert commands and all(len(a) == wire.command_size(7, 14) for a in commands)
    # The last command holds the last measured position.
    held = np.frombuffer(commands[-1], "<f8", 7, wire.HEADER.size + 8)
    np.testing.assert_array_equal(held, q)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_rt_client_compiles_warning_free(served, cc, tmp_path):
    if shutil.which(cc) is None:
        pytest.skip(f"no {cc}")
    controller = served[1].parent
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-c", "-o", str(tmp_path / "rt.o")]
    subprocess.run([cc, *flags, str(controller / "rt_client.c")], check=True, capture_output=True, cwd=controller)


def test_a_controller_folder_with_its_built_client_is_still_replaced_as_a_whole(tmp_path):
    from taskdsl import pipeline

    out = tmp_path / "controller"
    controller = pipeline.compile(TABLE2, out)
    subprocess.run(controller.manifest["rt_client_build"], shell=True, cwd=out, check=True)
    assert (out / "rt_client").is_file()
    pipeline.compile(TABLE2, out, force=True)  # the documented build's output does not make it a user's folder
    assert not (out / "rt_client").exists() and (out / "rt_client.c").is_file()
