"""Where the compiled step spends its instructions: callgrind on the C harness.

Instruction counts are repeatable on a shared VM where wall-clock times are not. Only the
calls inside ``<prefix>_step`` are collected (``--toggle-collect``), so reading the state
file and the one-time set-up do not count.
"""

from __future__ import annotations

import json
import re
import subprocess
import tempfile
from pathlib import Path

from .harness import daqp_harness, step_harness

_LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*([\d.]+)%\)\s+(.+?)\s*$")


def _annotate(out_file: Path, inclusive: bool) -> list[tuple[int, str]]:
    proc = subprocess.run(
        ["callgrind_annotate", f"--inclusive={'yes' if inclusive else 'no'}", "--threshold=99.5", str(out_file)],
        capture_output=True,
        text=True,
        check=True,
    )
    rows = []
    for line in proc.stdout.splitlines():
        match = _LINE.match(line)
        if match and ":" in match.group(3):
            function = re.sub(r"\s*\[.*\]$", "", match.group(3))
            rows.append((int(match.group(1).replace(",", "")), function))
    return rows


def _short(function: str) -> str:
    file, _, name = function.rpartition(":")
    return f"{Path(file).name}:{name}" if file else function


def _table(rows: list[tuple[int, str]], calls: int, total: int, limit: int) -> list[dict]:
    """The top functions, once each (callgrind_annotate lists some twice), without the harness frames."""
    seen, out = set(), []
    for ir, fn in rows:
        short = _short(fn)
        name = short.split(":")[-1]
        if short in seen or "main" in name or name.startswith("0x"):
            continue
        seen.add(short)
        out.append({"function": short, "instructions_per_step": round(ir / calls), "share": round(ir / total, 4)})
    return out[:limit]


def callgrind_daqp(problems: Path, steps: int) -> dict:
    """Instruction counts per ``daqp_quadprog`` call of the DAQP hierarchical harness."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = daqp_harness(work / "daqp_hiqp_harness")
        with open(problems, "rb") as f:
            count = int.from_bytes(f.read(32)[24:32], "little")
        passes = max(1, steps // count)
        out = work / "callgrind.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={out}",
                "--toggle-collect=daqp_quadprog",
                str(exe),
                str(problems),
                "0",
                str(passes),
                "-",
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        inclusive = _annotate(out, True)
    calls = passes * count
    total = next((ir for ir, fn in inclusive if fn.endswith(":daqp_quadprog")), None) or 1
    return {
        "steps": calls,
        "instructions_per_solve": round(total / calls),
        "inclusive": _table(inclusive, calls, total, 15),
    }


def callgrind_profile(folder: Path, states: Path, steps: int) -> dict:
    """Instruction counts per step of the controller in ``folder`` (built with ``-g``).

    Args:
        folder: compiled controller folder.
        states: state file (see :class:`suite.common.States`).
        steps: steps to run under callgrind (cycling through the states).

    Returns:
        Instructions per step, and the inclusive and self shares of the top functions.
    """
    manifest = json.loads((folder / "manifest.json").read_text())
    prefix = manifest["prefix"]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = step_harness(folder, work / "step_harness_g", extra_flags=("-g",))
        with open(states, "rb") as f:
            count = int.from_bytes(f.read(24)[16:24], "little")
        passes = max(1, steps // count)
        out = work / "callgrind.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={out}",
                f"--toggle-collect={prefix}_step",
                str(exe),
                str(states),
                "0",
                str(passes),
                "-",
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        inclusive, exclusive = _annotate(out, True), _annotate(out, False)
    calls = passes * count
    total = next((ir for ir, fn in inclusive if fn.endswith(f":{prefix}_step")), None) or sum(ir for ir, _ in exclusive)

    def table(rows: list[tuple[int, str]], limit: int) -> list[dict]:
        return _table(rows, calls, total, limit)

    return {
        "what": f"valgrind --tool=callgrind --toggle-collect={prefix}_step over {calls} steps (harness built with "
        "the library flags + -g, linked from the generated sources)",
        "steps": calls,
        "instructions_per_step": round(total / calls),
        "parts": _step_parts(inclusive, prefix, calls, total),
        "inclusive": table(inclusive, 25),
        "self": table(exclusive, 25),
    }


def _step_parts(rows: list[tuple[int, str]], prefix: str, calls: int, total: int) -> dict:
    """Instructions per step of ``<prefix>_evaluate`` (kinematics, Jacobians, bounds) and of each level."""
    parts: dict[str, dict] = {}
    pattern = re.compile(rf"^{re.escape(prefix)}_(evaluate|level_\d+)$")
    for ir, fn in rows:
        match = pattern.match(fn.rpartition(":")[2])
        if match and match.group(1) not in parts:
            parts[match.group(1)] = {"instructions_per_step": round(ir / calls), "share": round(ir / total, 4)}
    return dict(sorted(parts.items(), key=lambda kv: (kv[0] != "evaluate", len(kv[0]), kv[0])))
