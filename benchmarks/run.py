"""The taskdsl benchmark suite: ``python benchmarks/run.py [--quick]``.

Runs every comparison in a process of its own (single-threaded math libraries), writes
``benchmarks/results/<comparison>.json``, ``results/summary.json`` (figures, ratios and goals
of this run), appends the summary to ``results/history.json`` and renders
``results/summary.png`` and ``results/README.md``.

Comparisons (see ``suite/cases.py``): the compiled Table II step from C and from Python,
the interpreted CasADi/qpOASES cascade, DAQP's native hierarchical mode, pink's differential
IK, scaling over joints and levels, compile time, memory, and a callgrind profile.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from suite.common import BASELINE, RESULTS, Settings, machine, single_thread_env, write_result  # noqa: E402

ORDER = (
    "prepare",
    "compiled_c",
    "compiled_c_trajectory",
    "levels",
    "compiled_python",
    "reference",
    "daqp_hierarchical",
    "pink",
    "memory",
    "compile",
    "scaling",
    "profile",
)


def _worker(name: str, settings: Settings) -> int:
    from suite.cases import CASES

    record = CASES[name](settings)
    record["settings"] = {"quick": settings.quick}
    record["measured_on"] = machine()  # its load average: that of the minute the case ended in
    write_result(name, record)
    return 0


def _run_case(name: str, settings: Settings) -> tuple[bool, float, str]:
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, __file__, "--worker", name, "--settings", settings.to_json()],
        capture_output=True,
        text=True,
        env=single_thread_env(),
        check=False,
    )
    return proc.returncode == 0, time.perf_counter() - start, proc.stderr[-3000:]


def _render_again(baseline: bool) -> int:
    """Summarizes the result files again with the machine, durations and failures of the last summary."""
    from suite.common import read_result
    from suite.report import render, summarize

    last = read_result("summary")
    if last is None:
        print("no results/summary.json to render again: run the suite first", file=sys.stderr)
        return 2
    summary = summarize(last["machine"], Settings.make(last["quick"]), last["durations_s"], last["failed"])
    write_result("summary", summary)
    if baseline:
        write_result(BASELINE, summary)
    history_path = RESULTS / "history.json"
    history = json.loads(history_path.read_text()) if history_path.exists() else []
    if history and history[-1]["machine"]["date"] == summary["machine"]["date"]:
        history[-1] = summary  # the same run, summarized again
        write_result("history", history)
    render(summary, history)
    print(summary["text"], flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer states, calls and scaling points (about 3 minutes)")
    parser.add_argument(
        "--only", nargs="+", choices=ORDER, help="run these comparisons only (then re-render the summary)"
    )
    parser.add_argument("--no-bridge", action="store_true", help="skip the fresh-cache bridge build (about 2 minutes)")
    parser.add_argument("--no-profile", action="store_true", help="skip the callgrind profile")
    parser.add_argument(
        "--shared-jobs",
        type=int,
        metavar="N",
        help="how many other jobs share the machine during this run (kept with the machine's name)",
    )
    parser.add_argument(
        "--baseline",
        action="store_true",
        help="keep this run's summary as the issue 16 'before' (results/issue16_baseline.json)",
    )
    parser.add_argument(
        "--render-only",
        action="store_true",
        help="run nothing: summarize the result files again under the last run's machine record (after a report "
        "change)",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--settings", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.worker, Settings.from_json(args.settings))

    if args.render_only:
        return _render_again(args.baseline)
    profile = False if args.no_profile else (True if args.only and "profile" in args.only else None)
    settings = Settings.make(args.quick, bridge=False if args.no_bridge else None, profile=profile)
    names = [n for n in ORDER if (not args.only or n in args.only or n == "prepare")]
    if not settings.profile:
        names = [n for n in names if n != "profile"]
    print(f"taskdsl benchmarks ({'quick' if settings.quick else 'full'}): {', '.join(names)}", flush=True)
    durations, failed = {}, []
    for name in names:
        ok, seconds, stderr = _run_case(name, settings)
        durations[name] = round(seconds, 1)
        print(f"  {name:<18} {'ok' if ok else 'FAILED'} ({seconds:.1f} s)", flush=True)
        if not ok:
            failed.append(name)
            print("    " + "\n    ".join(stderr.strip().splitlines()[-12:]), flush=True)

    from suite.report import render, summarize

    host = machine()
    host["shared_with_other_jobs"] = args.shared_jobs
    summary = summarize(host, settings, durations, failed)
    write_result("summary", summary)
    if args.baseline:
        write_result(BASELINE, summary)
    history_path = RESULTS / "history.json"
    history = json.loads(history_path.read_text()) if history_path.exists() else []
    if not args.only:  # partial runs refresh the summary but are no run of their own
        history.append(summary)
        write_result("history", history)
    render(summary, history)
    print(summary["text"], flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
