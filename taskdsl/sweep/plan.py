"""The run plan of a sweep: every run's key values, seed and pushes, fixed before any runs.

``--set KEY=V1,V2,...`` (or ``KEY=START:STOP:N``, N values evenly spaced) gives a grid axis;
the grid is the product of the axes, in the order given. ``--random KEY=LO:HI`` with
``--samples N`` draws N points (uniform, every random key at once) and crosses them with the
grid. ``--seeds K`` repeats each point K times with other seeds, ``--pushes random:N`` gives
each run N random pushes drawn from its seed. The plan is a pure function of the command
line (``--seed`` included), so a plan digest tells whether ``--resume`` continues the same
sweep.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field

import numpy as np
import yaml

from taskdsl.errors import Location, SpecError
from taskdsl.spec.types import DisturbanceSpec
from taskdsl.sweep.keys import CODE, Key, KeyCatalog, Value, code_values

#: Random pushes: force magnitude range (N), length (s), and the share of the run they start in.
PUSH_FORCE = (5.0, 20.0)
PUSH_LENGTH = 0.2
PUSH_START = (0.1, 0.8)
_RANGE = re.compile(r"^\s*([-+0-9.eE]+)\s*:\s*([-+0-9.eE]+)\s*:\s*([0-9]+)\s*$")
_INTERVAL = re.compile(r"^\s*([-+0-9.eE]+)\s*:\s*([-+0-9.eE]+)\s*$")
_PUSHES = re.compile(r"^random:([0-9]+)$")
#: Most runs one sweep may plan (a typo in a range should not plan a billion runs).
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Run:
    """One simulation of the sweep.

    Attributes:
        index: its row in the results (0-based, plan order).
        seed: its seed (draws its pushes).
        values: (key, value) per swept key, in column order.
        variant: index of its compiled controller (code keys; 0 without them).
        pushes: (fx, fy, fz, start, end) per random push, N and s.
    """

    index: int
    seed: int
    values: tuple[tuple[str, Value], ...]
    variant: int = 0
    pushes: tuple[tuple[float, ...], ...] = ()

    def disturbances(self, body: str) -> tuple[DisturbanceSpec, ...]:
        return tuple(
            DisturbanceSpec(body=body, force=(fx, fy, fz), start=start, end=end)
            for fx, fy, fz, start, end in self.pushes
        )


@dataclass
class Plan:
    """Every run of a sweep and what they share."""

    spec_name: str
    keys: list[str]
    runs: list[Run]
    variants: list[tuple[tuple[str, Value], ...]]
    duration: float | None
    push_body: str | None = None
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "spec": self.spec_name,
            "keys": self.keys,
            "duration": self.duration,
            "push_body": self.push_body,
            "options": self.options,
            "variants": [[list(kv) for kv in v] for v in self.variants],
            "runs": [
                {
                    "index": r.index,
                    "seed": r.seed,
                    "values": [list(kv) for kv in r.values],
                    "variant": r.variant,
                    "pushes": [list(p) for p in r.pushes],
                }
                for r in self.runs
            ],
        }

    @property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def _split_top_level(text: str) -> list[str]:
    """``a,[1,2],b`` -> ``['a', '[1,2]', 'b']``: commas inside brackets stay."""
    parts: list[str] = []
    current: list[str] = []
    depth = 0
    for char in text:
        if char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
        if char == "," and depth == 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(char)
    parts.append("".join(current))
    return [p.strip() for p in parts]


def _number(text: str) -> int | float | None:
    """``text`` as an int or a float (``1e6`` too, which YAML 1.1 reads as a string), else ``None``."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return None


def _scalar_or_list(text: str, where: Location):
    """One value of ``--set``: a number, a name, or ``[a, b, ...]`` (numbers as :func:`_number` reads them)."""
    text = text.strip()
    if text.startswith("[") and text.endswith("]"):
        items = [t.strip() for t in text[1:-1].split(",")]
        numbers = [_number(t) for t in items]
        if all(n is not None for n in numbers) and items != [""]:
            return numbers
    number = _number(text)
    if number is not None:
        return number
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        raise SpecError(f"'{text}' is not a number, a [list] or a name", where) from None


def _key_and_text(argument: str, option: str) -> tuple[str, str, Location]:
    if "=" not in argument:
        raise SpecError(f"'{argument}': expected KEY=VALUES", Location(option))
    name, text = argument.split("=", 1)
    return name.strip(), text, Location(f"{option} {name.strip()}")


def parse_set(argument: str, catalog: KeyCatalog) -> tuple[Key, tuple[Value, ...]]:
    """One ``--set KEY=V1,V2,...`` or ``--set KEY=START:STOP:N``, checked against ``catalog``."""
    name, text, where = _key_and_text(argument, "--set")
    key = catalog.resolve(name, where)
    spaced = _RANGE.match(text)
    if spaced:
        try:
            start, stop, count = float(spaced[1]), float(spaced[2]), int(spaced[3])
        except ValueError:
            raise SpecError(f"'{text}': expected START:STOP:N (numbers, N >= 1)", where) from None
        if key.kind == CODE or not (1 <= count <= MAX_RUNS) or not math.isfinite(start + stop):
            raise SpecError(f"'{text}': START:STOP:N needs finite numbers, 1 <= N <= {MAX_RUNS}, a numeric key", where)
        raw: list = np.linspace(start, stop, count).tolist()
    else:
        raw = []
        for part in _split_top_level(text):
            if not part:
                raise SpecError(f"'{text}': an empty value; give V1,V2,... (vectors as [a, b, ...])", where)
            raw.append(_scalar_or_list(part, where))
    values = tuple(catalog.check(key, v, where) for v in raw)
    if len(set(map(repr, values))) != len(values):
        raise SpecError(f"'{text}': a value is given twice", where)
    return key, values


def parse_random(argument: str, catalog: KeyCatalog) -> tuple[Key, float, float]:
    """One ``--random KEY=LO:HI`` (a scalar key)."""
    name, text, where = _key_and_text(argument, "--random")
    key = catalog.resolve(name, where)
    interval = _INTERVAL.match(text)
    if interval is None or key.kind == CODE:
        raise SpecError(f"'{text}': expected LO:HI, two numbers, for a numeric key", where)
    low, high = float(interval[1]), float(interval[2])
    for bound in (low, high):
        catalog.check(key, bound, where)
    if not low < high:
        raise SpecError(f"'{text}': LO must be below HI", where)
    return key, low, high


def parse_pushes(text: str | None) -> int:
    if text is None:
        return 0
    match = _PUSHES.match(text.strip())
    if match is None or int(match[1]) > 100:
        raise SpecError(f"'{text}': expected random:N with 0 <= N <= 100", Location("--pushes"))
    return int(match[1])


def run_seed(base: int, index: int) -> int:
    """The seed of run ``index`` of a sweep with ``--seed base`` (31 bits, stable across versions)."""
    return int(np.random.SeedSequence([base, index]).generate_state(1)[0] >> 1)


def random_pushes(seed: int, count: int, duration: float) -> tuple[tuple[float, ...], ...]:
    """``count`` pushes drawn from ``seed``: a random direction, a force of PUSH_FORCE N,
    starting within PUSH_START of the run, for PUSH_LENGTH s."""
    rng = np.random.default_rng(seed)
    pushes = []
    for _ in range(count):
        direction = rng.normal(size=3)
        direction /= max(float(np.linalg.norm(direction)), 1e-12)
        force = direction * rng.uniform(*PUSH_FORCE)
        start = rng.uniform(PUSH_START[0] * duration, PUSH_START[1] * duration)
        pushes.append((*(float(f) for f in force), float(start), float(min(start + PUSH_LENGTH, duration))))
    return tuple(pushes)


def build_plan(
    catalog: KeyCatalog,
    sets: list[str],
    randoms: list[str],
    *,
    samples: int | None,
    seeds: int,
    pushes: str | None,
    duration: float | None,
    base_seed: int,
    push_body: str | None,
) -> Plan:
    """The plan of ``taskdsl sweep`` (every check before anything runs or is written)."""
    grid = [parse_set(a, catalog) for a in sets]
    random_axes = [parse_random(a, catalog) for a in randoms]
    names = [k.name for k, _ in grid] + [k.name for k, _, _ in random_axes]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SpecError(f"key '{repeated[0]}' is given twice", Location("--set/--random"))
    if random_axes and not samples:
        raise SpecError("--random needs --samples N (N >= 1)", Location("--samples"))
    if samples is not None and (samples < 1 or not random_axes):
        raise SpecError("--samples N takes N >= 1 and at least one --random key", Location("--samples"))
    if seeds < 1:
        raise SpecError(f"--seeds takes K >= 1; got {seeds}", Location("--seeds"))
    push_count = parse_pushes(pushes)
    total = duration if duration is not None else (catalog.spec.scene.duration if catalog.spec.scene else 0.0)
    if push_count and catalog.spec.scene is None:
        raise SpecError("--pushes needs a scene: in the spec", Location("--pushes"))
    points: list[tuple[tuple[str, Value], ...]] = [()] if not random_axes else []
    if random_axes:
        rng = np.random.default_rng(np.random.SeedSequence([base_seed, 0x5EED]))
        for _ in range(samples or 0):
            points.append(tuple((k.name, float(rng.uniform(lo, hi))) for k, lo, hi in random_axes))
    combos = list(itertools.product(*[[(k.name, v) for v in values] for k, values in grid]))
    count = len(combos) * len(points) * seeds
    if count > MAX_RUNS:
        raise SpecError(f"the sweep plans {count} runs, more than {MAX_RUNS}", Location("--set"))
    runs: list[Run] = []
    variants: list[tuple[tuple[str, Value], ...]] = []
    variant_index: dict = {}
    index = 0
    for combo in combos:
        for point in points:
            values = combo + point
            code = code_values(dict(values), catalog.keys)
            if code not in variant_index:
                variant_index[code] = len(variants)
                variants.append(code)
            for _ in range(seeds):
                seed = run_seed(base_seed, index)
                runs.append(Run(index, seed, values, variant_index[code], random_pushes(seed, push_count, total)))
                index += 1
    if not variants:
        variants.append(())
    options = {"seeds": seeds, "samples": samples, "pushes": push_count, "seed": base_seed}
    return Plan(catalog.spec.name, names, runs, variants, duration, push_body if push_count else None, options)
