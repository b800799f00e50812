"""The summary of one run: figures, ratios and goals, the PNG and the results README."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from .common import BASELINE, RESULTS, Settings, read_result  # noqa: E402

# Goals of issue 6. The step's goals are checked on the states of a simulated run (how a
# controller is called: each state follows the last) and, as a stress case, on independent
# random states (every level starts cold); "_random" keys hold the latter.
GOALS = {
    "c_median_us": 10.0,
    "c_p99_us": 30.0,
    "speedup_vs_reference": 30.0,
    "ratio_vs_daqp_hierarchical": 1.5,
    "python_overhead_us": 5.0,
    "compile_s": 15.0,
}
SHARE = "share_trajectory"  # issue 16 goals whose figure is a fraction (shown in %)
STEP_GOALS = ("c_median_us", "c_p99_us", "ratio_vs_daqp_hierarchical", "python_overhead_us")


# The case (result file) of each figure that ratios combine.
_CASE_OF = {
    "c_median_us": "compiled_c",
    "c_trajectory_median_us": "compiled_c_trajectory",
    "reference_median_us": "reference",
    "pink_median_us": "pink",
    "python_median_us": "compiled_python",
    "python_trajectory_median_us": "compiled_python",
    "daqp_hier_python_median_us": "daqp_hierarchical",
    "daqp_hier_trajectory_python_median_us": "daqp_hierarchical",
    "daqp_hier_c_median_us": "daqp_hierarchical",
    "daqp_hier_trajectory_c_median_us": "daqp_hierarchical",
}


def _get(record: dict | None, *path, default=None):
    for key in path:
        if not isinstance(record, dict) or key not in record:
            return default
        record = record[key]
    return record


def summarize(machine: dict, settings: Settings, durations: dict, failed: list[str]) -> dict:
    """Collects this run's result files into one summary with ratios and goal checks."""
    c = read_result("compiled_c")
    c_trajectory = read_result("compiled_c_trajectory")
    py = read_result("compiled_python")
    ref = read_result("reference")
    dq = read_result("daqp_hierarchical")
    pink = read_result("pink")
    comp = read_result("compile")
    mem = read_result("memory")
    scaling = read_result("scaling")
    profile = read_result("profile")
    levels = read_result("levels")

    c_med, c_p99 = _get(c, "timing", "median_us"), _get(c, "timing", "p99_us")
    figures = {
        "c_median_us": c_med,
        "c_p99_us": c_p99,
        "c_trajectory_median_us": _get(c_trajectory, "timing", "median_us"),
        "c_trajectory_p99_us": _get(c_trajectory, "timing", "p99_us"),
        "fallbacks_per_step_trajectory": _get(c_trajectory, "fallbacks_per_step"),
        "fallbacks_per_step": _get(c, "fallbacks_per_step"),
        "python_median_us": _get(py, "timing", "median_us"),
        "python_p99_us": _get(py, "timing", "p99_us"),
        "python_raw_ctypes_median_us": _get(py, "raw_ctypes_call", "median_us"),
        "python_trajectory_median_us": _get(py, "trajectory", "median_us"),
        "python_trajectory_p99_us": _get(py, "trajectory", "p99_us"),
        "reference_median_us": _get(ref, "timing", "median_us"),
        "reference_p99_us": _get(ref, "timing", "p99_us"),
        "daqp_hier_python_median_us": _get(dq, "python", "median_us"),
        "daqp_hier_python_p99_us": _get(dq, "python", "p99_us"),
        "daqp_hier_c_median_us": _get(dq, "c", "median_us"),
        "daqp_hier_c_p99_us": _get(dq, "c", "p99_us"),
        "daqp_hier_trajectory_python_median_us": _get(dq, "trajectory", "python", "median_us"),
        "daqp_hier_trajectory_python_p99_us": _get(dq, "trajectory", "python", "p99_us"),
        "daqp_hier_trajectory_c_median_us": _get(dq, "trajectory", "c", "median_us"),
        "daqp_hier_trajectory_c_p99_us": _get(dq, "trajectory", "c", "p99_us"),
        "pink_median_us": _get(pink, "timing", "median_us"),
        "pink_p99_us": _get(pink, "timing", "p99_us"),
        "compile_median_s": _get(comp, "median_s"),
        "compile_cli_cold_s": _get(comp, "cli_cold_process_s"),
        "bridge_build_first_run_s": _get(comp, "bridge_build_first_run_s"),
        "bridge_build_fresh_s": _get(comp, "fresh_cache", "bridge_build_s"),
        "fresh_cache_compile_total_s": _get(comp, "fresh_cache", "total_s"),
        "peak_rss_kb": _get(mem, "peak_rss_kb"),
        "allocations_in_loop": _get(mem, "allocations"),
        "create_rss_kb": (_get(mem, "rss_kb_after_create") - _get(mem, "rss_kb_before_create")) if mem else None,
        "bytes_per_step": _get(mem, "bytes_per_step"),
        "steps_counted": _get(mem, "steps_counted"),
        "instructions_per_step": _get(profile, "instructions_per_step"),
        "instructions_per_step_trajectory": _get(profile, "trajectory", "instructions_per_step"),
        "daqp_hier_instructions_per_solve": _get(profile, "daqp_hierarchical", "instructions_per_solve"),
        "daqp_hier_instructions_per_solve_trajectory": _get(
            profile, "daqp_hierarchical_trajectory", "instructions_per_solve"
        ),
        "evaluate_instruction_share": _get(profile, "parts", "evaluate", "share"),
        "evaluate_instruction_share_trajectory": _get(profile, "trajectory", "parts", "evaluate", "share"),
        "evaluate_median_us": _get(levels, "random", "evaluate", "median_us"),
        "evaluate_p99_us": _get(levels, "random", "evaluate", "p99_us"),
        "evaluate_trajectory_median_us": _get(levels, "trajectory", "evaluate", "median_us"),
        "evaluate_trajectory_p99_us": _get(levels, "trajectory", "evaluate", "p99_us"),
        "evaluate_share": _get(levels, "random", "evaluate_share_median"),
        "evaluate_share_trajectory": _get(levels, "trajectory", "evaluate_share_median"),
        "reference_max_abs_qdot_diff": _get(ref, "agreement_with_c", "max_abs_qdot_diff"),
        "reference_states_compared": _get(ref, "agreement_with_c", "states"),
    }

    def same_run(a: str, b: str) -> bool:
        return (a in durations) == (b in durations)

    # A figure that combines two cases only if they are of one run: a partial run that timed one
    # side leaves None (the machine's speed differs between runs).
    def combined(operation, a: str, b: str):
        x, y = figures[a], figures[b]
        if x is None or y is None or not same_run(_CASE_OF[a], _CASE_OF[b]):
            return None
        return operation(x, y)

    def ratio(x, y):
        return x / y if y else None

    def difference(x, y):
        return x - y

    c_trajectory_med = figures["c_trajectory_median_us"]
    ratios = {
        "speedup_vs_reference": combined(ratio, "reference_median_us", "c_median_us"),
        "ratio_vs_daqp_hierarchical": combined(
            ratio, "c_trajectory_median_us", "daqp_hier_trajectory_python_median_us"
        ),
        "ratio_vs_daqp_hierarchical_random": combined(ratio, "c_median_us", "daqp_hier_python_median_us"),
        "ratio_vs_daqp_hierarchical_c": combined(ratio, "c_trajectory_median_us", "daqp_hier_trajectory_c_median_us"),
        "ratio_vs_daqp_hierarchical_c_random": combined(ratio, "c_median_us", "daqp_hier_c_median_us"),
        "speedup_vs_pink": combined(ratio, "pink_median_us", "c_median_us"),
        "python_overhead_us": combined(difference, "python_trajectory_median_us", "c_trajectory_median_us"),
        "python_overhead_us_random": combined(difference, "python_median_us", "c_median_us"),
    }
    checks = {
        "c_median_us": (c_trajectory_med, "<="),
        "c_p99_us": (figures["c_trajectory_p99_us"], "<="),
        "c_median_us_random": (c_med, "<="),
        "c_p99_us_random": (c_p99, "<="),
        "speedup_vs_reference": (ratios["speedup_vs_reference"], ">="),
        "ratio_vs_daqp_hierarchical": (ratios["ratio_vs_daqp_hierarchical"], "<="),
        "ratio_vs_daqp_hierarchical_random": (ratios["ratio_vs_daqp_hierarchical_random"], "<="),
        "python_overhead_us": (ratios["python_overhead_us"], "<="),
        "python_overhead_us_random": (ratios["python_overhead_us_random"], "<="),
        "compile_s": (figures["compile_median_s"], "<="),
    }
    goals = {}
    for key, (value, op) in checks.items():
        target = GOALS[key.removesuffix("_random")]
        met = None if value is None else (value <= target if op == "<=" else value >= target)
        goals[key] = {"value": value, "goal": f"{op} {target:g}", "met": met}
    goals["zero_allocations"] = {
        "value": figures["allocations_in_loop"],
        "goal": "== 0",
        "met": None if figures["allocations_in_loop"] is None else figures["allocations_in_loop"] == 0,
    }

    summary = {
        "machine": machine,
        "quick": settings.quick,
        "durations_s": durations,
        "failed": failed,
        "figures": figures,
        "ratios": ratios,
        "goals": goals,
        "scaling": [
            {
                "joints": r["joints"],
                "levels": r["levels"],
                "rows": r["rows"],
                "median_us": r["timing"]["median_us"],
                "p99_us": r["timing"]["p99_us"],
                "daqp_median_us": _get(r, "daqp_hierarchical_c", "median_us"),
                "daqp_p99_us": _get(r, "daqp_hierarchical_c", "p99_us"),
                "ratio_vs_daqp_hierarchical_c": r.get("ratio_vs_daqp_hierarchical_c"),
            }
            for r in _get(scaling, "results", default=[])
        ],
        "scaling_growth": _get(scaling, "growth_exponents", default=[]),
        "levels": levels and {k: levels[k] for k in ("level_count", "trajectory", "random")},
        "profile_parts": {"random": _get(profile, "parts"), "trajectory": _get(profile, "trajectory", "parts")},
        "profile_top_trajectory": _get(profile, "trajectory", "inclusive", default=[])[:12],
        "measured": {
            name: (_get(record, "measured_on", "date"), _get(record, "measured_on", "load_average"))
            for name, record in (
                ("compiled_c", c),
                ("compiled_c_trajectory", c_trajectory),
                ("daqp_hierarchical", dq),
                ("levels", levels),
                ("scaling", scaling),
                ("profile", profile),
                ("memory", mem),
                ("reference", ref),
            )
        },
        "profile_top": _get(profile, "inclusive", default=[])[:12],
        "pink_note": _get(pink, "skipped"),
    }
    summary["loads"] = {name: load for name, (_, load) in summary["measured"].items()}
    summary["issue16"] = issue16_goals(summary)
    summary["text"] = _text(summary)
    return summary


def issue16_goals(s: dict) -> list[dict]:
    """Each goal of issue 16 next to this run's figure (None: not measured in the result files)."""
    f, r = s["figures"], s["ratios"]
    largest = max(s["scaling"], key=lambda x: (x["joints"], x["levels"]), default=None)
    growth = max(s["scaling_growth"], key=lambda x: x["levels"], default=None)
    share = f["evaluate_share_trajectory"]

    def goal(key, label, value, op, target, case, unit="", p99=None):
        met = None if value is None or target is None else (value <= target if op == "<=" else value >= target)
        return {
            "key": key,
            "goal": label,
            "value": value,
            "p99": p99,
            "unit": unit,
            "target": None
            if target is None
            else (f"{op} {100 * target:g}%" if key.endswith(SHARE) else f"{op} {target:g}{unit}"),
            "met": met,
            "load_average": s["loads"].get(case),
            "measured": s["measured"].get(case, (None, None))[0],
        }

    return [
        goal(
            "ratio_vs_daqp_hierarchical_c",
            "compiled step (kinematics included) / DAQP hierarchical from C, along a simulated run",
            r["ratio_vs_daqp_hierarchical_c"],
            "<=",
            1.0,
            "compiled_c_trajectory",
            "x",
        ),
        goal(
            "ratio_vs_daqp_hierarchical_c_random",
            "compiled step / DAQP hierarchical from C, random states",
            r["ratio_vs_daqp_hierarchical_c_random"],
            "<=",
            2.0,
            "compiled_c",
            "x",
        ),
        goal(
            "c_trajectory_median_us",
            "compiled step from C along the run (median, p99)",
            f["c_trajectory_median_us"],
            "<=",
            None,
            "compiled_c_trajectory",
            " us",
            f["c_trajectory_p99_us"],
        ),
        goal(
            "daqp_hier_trajectory_c_median_us",
            "DAQP hierarchical from C on the run's levels (median, p99)",
            f["daqp_hier_trajectory_c_median_us"],
            "<=",
            None,
            "daqp_hierarchical",
            " us",
            f["daqp_hier_trajectory_c_p99_us"],
        ),
        goal(
            "c_median_us",
            "compiled step from C, random states (median, p99)",
            f["c_median_us"],
            "<=",
            None,
            "compiled_c",
            " us",
            f["c_p99_us"],
        ),
        goal(
            "daqp_hier_c_median_us",
            "DAQP hierarchical from C, random states (median, p99)",
            f["daqp_hier_c_median_us"],
            "<=",
            None,
            "daqp_hierarchical",
            " us",
            f["daqp_hier_c_p99_us"],
        ),
        goal(
            "scaling_ratio_largest",
            "scaling: compiled step / DAQP hierarchical from C at "
            + (f"{largest['joints']} joints, {largest['levels']} levels" if largest else "the largest size"),
            largest and largest["ratio_vs_daqp_hierarchical_c"],
            "<=",
            1.5,
            "scaling",
            "x",
        ),
        goal(
            "scaling_exponent",
            "scaling: growth exponent over joints (time ~ joints^b), compiled step"
            + (
                f", {growth['levels']} levels, {min(growth['joints'])} to {max(growth['joints'])} joints"
                if growth
                else ""
            ),
            growth and growth["compiled"],
            "<=",
            None,
            "scaling",
        ),
        goal(
            "scaling_exponent_daqp",
            "scaling: growth exponent, DAQP hierarchical from C (same sizes)",
            growth and growth["daqp_hierarchical_c"],
            "<=",
            None,
            "scaling",
        ),
        goal(
            "fallbacks_per_step_trajectory",
            "levels the cascade's own solver left to DAQP, per step along the run (fallbacks)",
            f["fallbacks_per_step_trajectory"],
            "<=",
            0,
            "compiled_c_trajectory",
        ),
        goal(
            "fallbacks_per_step",
            "levels left to DAQP per step, random states",
            f["fallbacks_per_step"],
            "<=",
            None,
            "compiled_c",
        ),
        goal(
            "instructions_per_step_trajectory",
            "callgrind instructions per step along the run",
            f["instructions_per_step_trajectory"],
            "<=",
            25000,
            "profile",
        ),
        goal(
            "instructions_per_step",
            "callgrind instructions per step, random states",
            f["instructions_per_step"],
            "<=",
            None,
            "profile",
        ),
        goal(
            "daqp_hier_instructions_per_solve_trajectory",
            "callgrind instructions per DAQP hierarchical solve (daqp_quadprog), the run's levels",
            f["daqp_hier_instructions_per_solve_trajectory"],
            "<=",
            None,
            "profile",
        ),
        goal(
            "daqp_hier_instructions_per_solve",
            "callgrind instructions per DAQP hierarchical solve, random states",
            f["daqp_hier_instructions_per_solve"],
            "<=",
            None,
            "profile",
        ),
        goal(
            "evaluate_share_trajectory",
            "kinematics kernel (evaluate) share of the step along the run, time (median of per-step shares)",
            share,
            "<=",
            0.30,
            "levels",
        ),
        goal(
            "evaluate_instruction_share_trajectory",
            "kinematics kernel share of the step's instructions along the run (callgrind)",
            f["evaluate_instruction_share_trajectory"],
            "<=",
            0.30,
            "profile",
        ),
        goal(
            "allocations_in_loop",
            "allocations per step (malloc-counting build)",
            f["allocations_in_loop"],
            "<=",
            0,
            "memory",
        ),
        goal(
            "reference_max_abs_qdot_diff",
            f"largest abs(qdot - qdot_qpOASES) on {f['reference_states_compared']} random Table II states (the 1e-8 "
            "relative cross-check itself is in the tests)",
            f["reference_max_abs_qdot_diff"],
            "<=",
            None,
            "reference",
        ),
    ]


def _fmt(value, unit: str = "", digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def _value(g: dict, digits: int = 2) -> str:
    """A goal's figure, with its p99 when it has one."""
    if g["value"] is None:
        return "n/a"
    if g["key"].endswith(SHARE):
        text = f"{100 * g['value']:.1f}%"
    elif g["key"].endswith("_diff"):
        text = f"{g['value']:.1e}"
    elif g["key"].startswith("fallbacks"):
        text = f"{g['value']:.4f}"
    elif isinstance(g["value"], int):
        text = f"{g['value']}"
    else:
        text = f"{g['value']:.{digits}f}{g['unit']}"
    return text + (f" (p99 {g['p99']:.{digits}f}{g['unit']})" if g.get("p99") is not None else "")


def _text(s: dict) -> str:
    f, r, m = s["figures"], s["ratios"], s["machine"]
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores, {m['date']} (load {m['load_average']})",
        f"compiled step from C:      median {_fmt(f['c_median_us'], ' us', 2)}, p99 {_fmt(f['c_p99_us'], ' us', 2)} "
        "(random states); "
        f"median {_fmt(f['c_trajectory_median_us'], ' us', 2)}, p99 {_fmt(f['c_trajectory_p99_us'], ' us', 2)} (along "
        "a simulated run)",
        f"Controller.step (Python):  median {_fmt(f['python_median_us'], ' us', 2)}, overhead "
        f"{_fmt(r['python_overhead_us_random'], ' us', 2)} "
        f"(random states; bare ctypes call {_fmt(f['python_raw_ctypes_median_us'], ' us', 2)}); median "
        f"{_fmt(f['python_trajectory_median_us'], ' us', 2)}, overhead {_fmt(r['python_overhead_us'], ' us', 2)} "
        "(along the run)",
        f"reference qpOASES cascade: median {_fmt(f['reference_median_us'], ' us')}, speed-up "
        f"{_fmt(r['speedup_vs_reference'], 'x')}",
        f"DAQP hierarchical:         Python median {_fmt(f['daqp_hier_python_median_us'], ' us', 2)}, p99 "
        f"{_fmt(f['daqp_hier_python_p99_us'], ' us', 2)} "
        f"(ratio {_fmt(r['ratio_vs_daqp_hierarchical_random'], 'x', 2)}), "
        f"C median {_fmt(f['daqp_hier_c_median_us'], ' us', 2)}, p99 {_fmt(f['daqp_hier_c_p99_us'], ' us', 2)} (ratio "
        f"{_fmt(r['ratio_vs_daqp_hierarchical_c_random'], 'x', 2)}) on random states; "
        f"Python median {_fmt(f['daqp_hier_trajectory_python_median_us'], ' us', 2)}, p99 "
        f"{_fmt(f['daqp_hier_trajectory_python_p99_us'], ' us', 2)} (ratio "
        f"{_fmt(r['ratio_vs_daqp_hierarchical'], 'x', 2)}), "
        f"C median {_fmt(f['daqp_hier_trajectory_c_median_us'], ' us', 2)}, p99 "
        f"{_fmt(f['daqp_hier_trajectory_c_p99_us'], ' us', 2)} (ratio "
        f"{_fmt(r['ratio_vs_daqp_hierarchical_c'], 'x', 2)}) along the run",
        f"pink solve_ik:             median {_fmt(f['pink_median_us'], ' us')}"
        + (f" ({s['pink_note']})" if s["pink_note"] else ""),
        f"compile (bridge cached):   median {_fmt(f['compile_median_s'], ' s', 2)}; cold CLI process "
        f"{_fmt(f['compile_cli_cold_s'], ' s', 2)}; "
        f"bridge build {_fmt(f['bridge_build_fresh_s'] or f['bridge_build_first_run_s'], ' s')}",
        f"memory: peak RSS {_fmt(f['peak_rss_kb'], ' kB', 0)}; allocations in {f['steps_counted']} steps: "
        f"{f['allocations_in_loop']}",
        "issue 16 (one run, same states; load average at the end of each case):",
        *(
            f"  {g['key']}: {_value(g)} (goal {g['target'] or 'reported'}; load {g['load_average']})"
            for g in s["issue16"]
        ),
        "goals (issue 6): "
        + ", ".join(
            f"{k} {'met' if g['met'] else 'MISSED' if g['met'] is False else 'n/a'}" for k, g in s["goals"].items()
        ),
    ]
    return "\n".join(lines)


def render(summary: dict, history: list[dict]) -> None:
    """Writes ``results/summary.png`` and ``results/README.md``."""
    _plot(summary)
    _readme(summary, history)


def _plot(s: dict) -> None:
    f = s["figures"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2))
    bars = [
        ("compiled step\n(C, along a run)", f["c_trajectory_median_us"], f["c_trajectory_p99_us"]),
        ("compiled step\n(C, random states)", f["c_median_us"], f["c_p99_us"]),
        ("Controller.step\n(Python)", f["python_median_us"], f["python_p99_us"]),
        ("DAQP hier.\n(C, no kin.)", f["daqp_hier_c_median_us"], f["daqp_hier_c_p99_us"]),
        ("DAQP hier.\n(Python, no kin.)", f["daqp_hier_python_median_us"], f["daqp_hier_python_p99_us"]),
        ("pink solve_ik\n(weighted)", f["pink_median_us"], f["pink_p99_us"]),
        ("qpOASES cascade\n(reference)", f["reference_median_us"], f["reference_p99_us"]),
    ]
    bars = [b for b in bars if b[1] is not None]
    ax = axes[0]
    x = range(len(bars))
    ax.bar([i - 0.2 for i in x], [b[1] for b in bars], 0.4, label="median")
    ax.bar([i + 0.2 for i in x], [b[2] for b in bars], 0.4, label="p99")
    ax.set_yscale("log")
    ax.set_xticks(list(x), [b[0].replace("\n", " ") for b in bars], fontsize=7, rotation=25, ha="right")
    ax.set_ylabel("time per call (us, log)")
    ax.axhline(10, color="k", ls="--", lw=0.8)
    ax.text(len(bars) - 0.5, 11, "10 us goal", ha="right", fontsize=8)
    ax.set_title("Table II (LWR, 4 levels): one control step")
    ax.legend(fontsize=8)
    for i, b in enumerate(bars):
        ax.text(i - 0.2, b[1] * 1.08, f"{b[1]:.1f}", ha="center", fontsize=7)

    ax = axes[1]
    rows = s["scaling"]
    for joints in sorted({r["joints"] for r in rows}):
        same = sorted((r for r in rows if r["joints"] == joints), key=lambda r: r["levels"])
        line = ax.plot([r["levels"] for r in same], [r["median_us"] for r in same], "o-", label=f"{joints} joints")
        daqp = [r for r in same if r.get("daqp_median_us") is not None]
        if daqp:
            ax.plot(
                [r["levels"] for r in daqp],
                [r["daqp_median_us"] for r in daqp],
                "x--",
                color=line[0].get_color(),
                label=f"{joints} joints, DAQP hier. (no kin.)",
            )
    ax.set_yscale("log")
    ax.set_xlabel("priority levels")
    ax.set_ylabel("median per step (us, log)")
    ax.set_title("scaling: synthetic chains (C harness)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[2]
    along = bool(s.get("profile_top_trajectory"))
    profile = s["profile_top_trajectory"] if along else s["profile_top"]
    top = [p for p in profile if not p["function"].endswith("_step") and p["share"] < 0.999][:8]
    if top:
        ax.barh([p["function"][-38:] for p in top][::-1], [100 * p["share"] for p in top][::-1])
        ax.set_xlabel("share of the step's instructions (inclusive, %)")
        count = s["figures"]["instructions_per_step_trajectory" if along else "instructions_per_step"]
        ax.set_title(f"callgrind{' along the run' if along else ''}: {count} instructions per step")
        ax.tick_params(axis="y", labelsize=7)
    else:
        ax.axis("off")
    m = s["machine"]
    fig.suptitle(
        f"taskdsl benchmarks - {m['cpu']}, {m['cores']} cores, {m['date']}" + (" (quick)" if s["quick"] else ""),
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(RESULTS / "summary.png", dpi=110)
    plt.close(fig)


def _readme(s: dict, history: list[dict]) -> None:
    f, r, g, m = s["figures"], s["ratios"], s["goals"], s["machine"]
    runs = history[-2:] if len(history) >= 2 else history

    def row(label, key, unit, digits=2, source="figures"):
        cells = [_fmt(h[source].get(key), unit, digits) for h in runs]
        return f"| {label} | " + " | ".join(cells) + " |"

    def mark(key):
        met = g[key]["met"]
        return "met" if met else ("**missed**" if met is False else "n/a")

    header = " | ".join(
        f"run {h['machine']['date']} ({h['machine']['cpu']}){' (quick)' if h['quick'] else ''}" for h in runs
    )
    lines = [
        "# Benchmark results",
        "",
        "Written by `python benchmarks/run.py` (DO NOT EDIT by hand). Latest run on "
        f"**{m['cpu']}, {m['cores']} cores**, {m['date']}, load average {m['load_average']} "
        "(a shared 2-core VM"
        + _shared_with(m, " during the run")
        + ": figures are noisy; each run's ratios are taken within that run).",
        "",
        "![summary](summary.png)",
        "",
        *_issue16_section(s, read_result(BASELINE)),
        "## Table II spec (LWR, 4 task levels + joint safety bounds), median / p99 per call",
        "",
        f"| figure | {header} |",
        "|---" * (len(runs) + 1) + "|",
        row("compiled step from C, median", "c_median_us", " us"),
        row("compiled step from C, p99", "c_p99_us", " us"),
        row("compiled step from C along a simulated run, median", "c_trajectory_median_us", " us"),
        row("compiled step from C along a simulated run, p99", "c_trajectory_p99_us", " us"),
        row("Controller.step from Python, median", "python_median_us", " us"),
        row("Controller.step from Python, p99", "python_p99_us", " us"),
        row("Controller.step from Python along a simulated run, median", "python_trajectory_median_us", " us"),
        row("Controller.step from Python along a simulated run, p99", "python_trajectory_p99_us", " us"),
        row("bare ctypes call, median", "python_raw_ctypes_median_us", " us"),
        row("reference cascade (CasADi qpOASES, Python), median", "reference_median_us", " us", 0),
        row("reference cascade, p99", "reference_p99_us", " us", 0),
        row("DAQP hierarchical, daqp.solve from Python, median (no kinematics)", "daqp_hier_python_median_us", " us"),
        row("DAQP hierarchical, daqp_quadprog from C, median (no kinematics)", "daqp_hier_c_median_us", " us"),
        row(
            "DAQP hierarchical on the run's states, daqp.solve from Python, median",
            "daqp_hier_trajectory_python_median_us",
            " us",
        ),
        row("DAQP hierarchical on the run's states, from C, median", "daqp_hier_trajectory_c_median_us", " us"),
        row("pink solve_ik (weighted IK, not the same problem), median", "pink_median_us", " us", 0),
        row("compile to a built library (bridge cached), median", "compile_median_s", " s"),
        row("compile in a cold CLI process (imports included)", "compile_cli_cold_s", " s"),
        row("one-time bridge build (fresh cache)", "bridge_build_fresh_s", " s", 0),
        row("one-time bridge build (first run, from its build.log)", "bridge_build_first_run_s", " s", 0),
        row("peak RSS of the C harness process", "peak_rss_kb", " kB", 0),
        row("resident memory added by create (workspace, library pages)", "create_rss_kb", " kB", 0),
        row("allocations inside the step loop", "allocations_in_loop", "", 0),
        row("instructions per step (callgrind)", "instructions_per_step", "", 0),
        "",
        "## Ratios and goals (issue 6), latest run",
        "",
        "| goal | value | target | status |",
        "|---|---|---|---|",
        f"| compiled step from C, median, along a simulated run | {_fmt(f['c_trajectory_median_us'], ' us', 2)} | <= "
        f"10 us | {mark('c_median_us')} |",
        f"| compiled step from C, p99, along a simulated run | {_fmt(f['c_trajectory_p99_us'], ' us', 2)} | <= 30 us "
        f"| {mark('c_p99_us')} |",
        f"| compiled step from C, median, random states (stress: cold starts) | {_fmt(f['c_median_us'], ' us', 2)} | "
        f"<= 10 us | {mark('c_median_us_random')} |",
        f"| compiled step from C, p99, random states (stress) | {_fmt(f['c_p99_us'], ' us', 2)} | <= 30 us | "
        f"{mark('c_p99_us_random')} |",
        f"| speed-up over the interpreted cascade (random states) | {_fmt(r['speedup_vs_reference'], 'x')} | >= 30x | "
        f"{mark('speedup_vs_reference')} |",
        "| compiled step / DAQP hierarchical (daqp.solve), along the run | "
        f"{_fmt(r['ratio_vs_daqp_hierarchical'], 'x', 2)} | <= 1.5x | {mark('ratio_vs_daqp_hierarchical')} |",
        "| compiled step / DAQP hierarchical (daqp.solve), random states | "
        f"{_fmt(r['ratio_vs_daqp_hierarchical_random'], 'x', 2)} | <= 1.5x | "
        f"{mark('ratio_vs_daqp_hierarchical_random')} |",
        "| compiled step / DAQP hierarchical from C (extra), along the run / random | "
        f"{_fmt(r['ratio_vs_daqp_hierarchical_c'], 'x', 2)} / "
        f"{_fmt(r['ratio_vs_daqp_hierarchical_c_random'], 'x', 2)} | (<= 1.5x) | - |",
        f"| Python overhead over the C call, along the run | {_fmt(r['python_overhead_us'], ' us', 2)} | <= 5 us | "
        f"{mark('python_overhead_us')} |",
        f"| Python overhead over the C call, random states | {_fmt(r['python_overhead_us_random'], ' us', 2)} | <= 5 "
        f"us | {mark('python_overhead_us_random')} |",
        f"| compile time, bridge cached | {_fmt(f['compile_median_s'], ' s', 2)} | <= 15 s | {mark('compile_s')} |",
        f"| allocations per step | {_fmt(f['bytes_per_step'], ' B', 0)} ({f['allocations_in_loop']} calls in "
        f"{f['steps_counted']} steps) | 0 | {mark('zero_allocations')} |",
        "",
        "Notes:",
        "- The C harness (`codegen/harness/step_harness.c`) is built with the library's flags and linked with the "
        "shipped "
        "`lib<prefix>.so`; it times each call with `clock_gettime` over random states (q within 90% of the limits, "
        "|K (q_v - q)| below 80% of the torque limit, `target: initial` resolved near q_v).",
        "- The run's states: the consecutive controller inputs of a simulated Table II run (12 s), replayed in order; "
        "the compiled step warm-starts each level from its working set of the step before, as in use. Random states "
        "start every level cold (from the working set of the level above).",
        "- DAQP's hierarchical mode gets the level matrices and bounds evaluated beforehand: its figure excludes the "
        "kinematics that the compiled step includes; it keeps no state between calls (cold on both state sets). It "
        "minimizes row-normalized violations per level, the cascade the raw ones plus rho |qdot|^2 in every level.",
        "- pink solves a weighted pose + posture problem with limits (no strict priorities): the user's alternative, "
        "not an equal problem." + (f" Skipped: {s['pink_note']}" if s["pink_note"] else ""),
        "- The step's parts (`benchmarks/suite/level_harness.c`): `<prefix>_evaluate` and `<prefix>_level_k` of the "
        "shipped library, one clock_gettime pair around each, replayed over the same states in the same order (the "
        "workspace first put in the run's warm or the random states' cold state by two steps); the step's input "
        "checks and output copies are outside the parts.",
        "- Callgrind counts the instructions inside `<prefix>_step` (harness built from the generated sources with "
        "`-g`), over every state of the run in order and over the random states; DAQP's hierarchical mode is counted "
        "inside `daqp_quadprog` on the same levels.",
        "",
    ]
    lines += _scaling_section(s)
    lines += _levels_section(s)
    if s["profile_top"]:
        lines += [
            "",
            "## Where the step's instructions go (callgrind, inclusive)",
            "",
            "| function | instructions per step | share |",
            "|---|---|---|",
        ]
        lines += [
            f"| `{p['function']}` | {p['instructions_per_step']} | {100 * p['share']:.1f}% |" for p in s["profile_top"]
        ]
    if s.get("profile_top_trajectory"):
        lines += [
            "",
            "## Where the step's instructions go along the run (callgrind, inclusive)",
            "",
            "| function | instructions per step | share |",
            "|---|---|---|",
        ]
        lines += [
            f"| `{p['function']}` | {p['instructions_per_step']} | {100 * p['share']:.1f}% |"
            for p in s["profile_top_trajectory"]
        ]
    readme = RESULTS / "README.md"
    kept = _marked_sections(readme.read_text()) if readme.exists() else []
    readme.write_text("\n".join(lines + kept) + "\n")


#: A section another benchmark writes into the results README (``<!-- robots.py: begin -->`` ...
#: ``<!-- robots.py: end -->``, see benchmarks/robots.py): kept when the suite rewrites the file.
MARKED_SECTION = re.compile(r"^<!-- (?P<name>[\w.]+): begin -->$.*?^<!-- (?P=name): end -->$", re.S | re.M)


def _marked_sections(text: str) -> list[str]:
    """The marked sections of the results README, each preceded by a blank line."""
    return [part for match in MARKED_SECTION.finditer(text) for part in ("", match.group(0))]


def _shared_with(machine: dict, when: str = "") -> str:
    """', shared with N other jobs' from a run's machine record, or nothing if N was not given."""
    shared = machine.get("shared_with_other_jobs")
    return f", shared with {shared} other jobs{when}" if shared is not None else ""


def _issue16_section(s: dict, baseline: dict | None) -> list[str]:
    """Issue 16's goals: the baseline run (before the solver work), this run, the target."""
    before = {g["key"]: g for g in (baseline or {}).get("issue16", [])}
    bm = (baseline or {}).get("machine", {})
    base_label = f"before ({bm.get('date', 'n/a')})" if baseline else "before (no baseline kept)"
    lines = [
        "## Issue 16: goals, before and now (one run each, same states within a run)",
        "",
        "The 'before' column is the run kept with `run.py --baseline` "
        + (
            f"on {bm.get('cpu')}, {bm.get('cores')} cores"
            + _shared_with(bm)
            + f", load average {bm.get('load_average')}"
            if baseline
            else "(none yet)"
        )
        + "; next to each figure the load average of the minute its case ended in, and when (a partial run "
        "`--only ...` keeps the other cases' figures from earlier runs). Microseconds do not carry from one "
        "machine to another; the ratios do.",
        "",
        f"| goal | {base_label} | load | now ({s['machine']['date']}) | load | target | status |",
        "|---|---|---|---|---|---|---|",
    ]

    def when(g: dict | None) -> str:
        if not g or g["load_average"] is None:
            return ""
        return f"{g['load_average']}" + (f" at {g['measured']}" if g.get("measured") else "")

    for g in s["issue16"]:
        b = before.get(g["key"])
        status = "met" if g["met"] else ("**missed**" if g["met"] is False else "-")
        lines.append(
            f"| {g['goal']} | {_value(b) if b else 'n/a'} | {when(b)} | {_value(g)} | {when(g)} | "
            f"{g['target'] or 'reported'} | {status} |"
        )
    lines += [
        "",
        "Not measured by the suite: the 1e-8 relative cross-check on 1000+ states of the five cascade specs "
        "(tests/runtime/test_crosscheck.py), and the fallbacks along the other shipped cascade specs' runs "
        "(tests/codegen/test_cascade_solver.py: 0).",
        "",
    ]
    return lines


def _scaling_section(s: dict) -> list[str]:
    scaling = s["scaling"]
    if not scaling:
        return []
    joints = sorted({x["joints"] for x in scaling})
    levels = sorted({x["levels"] for x in scaling})
    lines = [
        "## Scaling (random states, from C, median us): compiled step / DAQP hierarchical (no kinematics) = ratio",
        "",
        "| levels | " + " | ".join(f"{j} joints" for j in joints) + " |",
        "|---" * (len(joints) + 1) + "|",
    ]
    for lv in levels:
        cells = []
        for j in joints:
            hit = next((x for x in scaling if x["joints"] == j and x["levels"] == lv), None)
            if hit is None:
                cells.append("-")
            elif hit.get("daqp_median_us") is None:
                cells.append(f"{hit['median_us']:.1f} ({hit['rows']} rows)")
            else:
                cells.append(
                    f"{hit['median_us']:.1f} (p99 {hit['p99_us']:.1f}) / {hit['daqp_median_us']:.1f} "
                    f"(p99 {hit['daqp_p99_us']:.1f}) = {hit['ratio_vs_daqp_hierarchical_c']:.2f}x, {hit['rows']} rows"
                )
        lines.append(f"| {lv} | " + " | ".join(cells) + " |")
    if s.get("scaling_growth"):
        lines += [
            "",
            "Growth over joints, time ~ joints^b (least squares on log time vs log joints):",
            "",
            "| levels | joints | b, compiled step | b, DAQP hierarchical |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| {x['levels']} | {', '.join(str(j) for j in x['joints'])} | {x['compiled']:.2f} | "
            f"{x['daqp_hierarchical_c']:.2f} |"
            for x in s["scaling_growth"]
        ]
    lines.append(f"\nLoad average at the end of the scaling case: {s['loads'].get('scaling')}.")
    return lines


def _levels_section(s: dict) -> list[str]:
    lv = s.get("levels")
    if not lv:
        return []
    lines = [
        "",
        "## Where the Table II step's time goes (evaluate and each level timed apart, from C)",
        "",
        f"Load average at the end of the case: {s['loads'].get('levels')}. Instruction shares from the callgrind "
        "profile of the same states.",
        "",
        "| part | along the run: median / p99 (us) | instructions | random states: median / p99 (us) | instructions |",
        "|---|---|---|---|---|",
    ]
    parts = s["profile_parts"]
    names = ["evaluate"] + [f"level_{k + 1}" for k in range(lv["level_count"])]
    labels = ["evaluate (kinematics, Jacobians, bounds)"] + [f"level {k + 1}" for k in range(lv["level_count"])]
    for name, label, k in zip(names, labels, range(len(names)), strict=True):
        cells = []
        for state_set in ("trajectory", "random"):
            t = lv[state_set]["evaluate"] if k == 0 else lv[state_set]["levels"][k - 1]
            ins = _get(parts, state_set, name)
            cells.append(f"{t['median_us']:.2f} / {t['p99_us']:.2f}")
            cells.append(f"{ins['instructions_per_step']} ({100 * ins['share']:.1f}%)" if ins else "n/a")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    t, r = lv["trajectory"], lv["random"]
    lines += [
        f"| sum of the parts | {t['sum_of_parts']['median_us']:.2f} / {t['sum_of_parts']['p99_us']:.2f} | | "
        f"{r['sum_of_parts']['median_us']:.2f} / {r['sum_of_parts']['p99_us']:.2f} | |",
        "",
        "Kinematics kernel share of the step's time (median of per-step shares): "
        f"{100 * t['evaluate_share_median']:.1f}% along the run, "
        f"{100 * r['evaluate_share_median']:.1f}% on random states.",
        "",
    ]
    return lines
