"""The robot-over-UDP wire format: ``taskdsl serve`` (the robot) and the generated ``rt_client.c``.

One definition for both ends: the server (:mod:`taskdsl.sim.udp_robot`) packs and unpacks
with :mod:`struct` from these layouts, the client template gets the same numbers through
:func:`template_context`. Every datagram is little-endian and starts with the same 12-byte
header ``magic (4 bytes "TDSL"), version (u16), kind (u16), seq (u32)``; its size is fixed by
its kind and the controller's sizes (n joints, r task rows), and a datagram of any other size,
magic, version or kind is counted and dropped by the receiver, never read past its end.

==========  ===========  ==============================================================
kind        direction    body after the header
==========  ===========  ==============================================================
1 HELLO     client->robot  spec digest (64 ASCII hex), n (u32), rows (u32)
2 WELCOME   robot->client  n (u32), rows (u32), period (f64, s)
3 REFUSE    robot->client  reason (120 bytes, ASCII, NUL-padded)
4 STATE     robot->client  t (f64, s), q[n] (f64, rad), tau[n] (f64, Nm): seq counts the states
5 COMMAND   client->robot  status (i32), reserved (u32), q_v[n] (f64, rad), sigma[rows] (f64):
                          seq is the seq of the STATE it answers
6 END       robot->client  (none): the run is over
7 BYE       client->robot  (none): the client stops
==========  ===========  ==============================================================

Like KUKA's FRI the robot sends a STATE every control period and the controller answers
each with a COMMAND; the robot applies the newest command it has at its next period and
holds position (q_v = the measured q) when commands stop for longer than its timeout.
"""

from __future__ import annotations

import struct
from typing import Any

MAGIC = b"TDSL"
VERSION = 1

HELLO, WELCOME, REFUSE, STATE, COMMAND, END, BYE = 1, 2, 3, 4, 5, 6, 7
KIND_NAMES = {
    HELLO: "HELLO",
    WELCOME: "WELCOME",
    REFUSE: "REFUSE",
    STATE: "STATE",
    COMMAND: "COMMAND",
    END: "END",
    BYE: "BYE",
}

HEADER = struct.Struct("<4sHHI")
DIGEST_BYTES = 64
REASON_BYTES = 120
HELLO_BODY = struct.Struct(f"<{DIGEST_BYTES}sII")
WELCOME_BODY = struct.Struct("<IId")
REFUSE_BODY = struct.Struct(f"<{REASON_BYTES}s")
#: The largest UDP datagram (IPv4) and the most either end reads: anything longer is
#: truncated by the socket and then refused for its size. A controller whose COMMAND would
#: be longer (about 8000 task rows) cannot be served (both ends say so before the run).
MAX_DATAGRAM = 65507


def state_size(n: int) -> int:
    """Bytes of a STATE datagram for ``n`` joints."""
    return HEADER.size + 8 + 16 * n


def command_size(n: int, rows: int) -> int:
    """Bytes of a COMMAND datagram for ``n`` joints and ``rows`` task rows."""
    return HEADER.size + 8 + 8 * n + 8 * rows


def header(kind: int, seq: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, kind, seq & 0xFFFFFFFF)


def template_context() -> dict[str, Any]:
    """The numbers the C client is generated with (the ``udp`` key of the templates)."""
    return {
        "magic": MAGIC.decode(),
        "version": VERSION,
        "kinds": {name: kind for kind, name in KIND_NAMES.items()},
        "header_bytes": HEADER.size,
        "digest_bytes": DIGEST_BYTES,
        "reason_bytes": REASON_BYTES,
        "max_datagram": MAX_DATAGRAM,
    }
