"""User-defined tasks: a formula over named robot quantities, parsed safely (never ``eval``).

Grammar (usual precedence; ``^`` is power and binds right)::

    expr    := term (('+' | '-') term)*
    term    := factor (('*' | '/') factor)*
    factor  := ('-' | '+') factor | power
    power   := postfix ('^' factor)?
    postfix := atom ('.' ('x' | 'y' | 'z') | '[' INT (',' INT)? ']')*
    atom    := NUMBER | NAME | NAME '(' args ')' | '(' expr ')'

Names: ``q`` (virtual joint positions q_v), a joint name (one entry of q_v), ``tau``
(static joint torques K (q_v - q)), ``pi``. Functions: ``position(frame)`` (3-vector, world),
``rotation(frame)`` (3x3), ``sin cos tan asin acos atan atan2 sqrt abs exp log min max
norm dot cross``. Indices are 0-based. In Python, ``expr`` may also be a callable taking a
:class:`Quantities` and returning a casadi expression.
"""

from __future__ import annotations

import operator
import re
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from taskdsl.errors import SpecError
from taskdsl.tasks.base import Task, register

_TOKEN = re.compile(
    r"\s*(?:(?P<number>\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z_0-9]*)|(?P<op>[-+*/^().,\[\]]))"
)

_UNARY: dict[str, Callable[[ca.SX], ca.SX]] = {
    "sin": ca.sin,
    "cos": ca.cos,
    "tan": ca.tan,
    "asin": ca.asin,
    "acos": ca.acos,
    "atan": ca.atan,
    "sqrt": ca.sqrt,
    "abs": ca.fabs,
    "exp": ca.exp,
    "log": ca.log,
    "norm": ca.norm_2,
}
_BINARY: dict[str, Callable[[ca.SX, ca.SX], ca.SX]] = {
    "atan2": ca.atan2,
    "min": ca.fmin,
    "max": ca.fmax,
    "dot": ca.dot,
    "cross": ca.cross,
}
FUNCTIONS = tuple(sorted([*_UNARY, *_BINARY, "position", "rotation"]))
# Nesting depth of signs, parentheses and calls a formula may have (Python's stack is the limit).
MAX_DEPTH = 100


class Quantities:
    """The robot quantities an expression may use, as casadi expressions of q_v."""

    def __init__(self, task: Task) -> None:
        self._context = task.context

    @property
    def q(self) -> ca.SX:
        return self._context.q_v

    @property
    def tau(self) -> ca.SX:
        return self._context.stiffness * (self._context.q_v - self._context.q)

    def joint(self, name: str) -> ca.SX:
        return self._context.q_v[self._context.robot.joint_names.index(name)]

    def position(self, frame: str) -> ca.SX:
        return self._context.kinematics.position(frame, self._context.q_v)

    def rotation(self, frame: str) -> ca.SX:
        return self._context.kinematics.rotation(frame, self._context.q_v)


@dataclass
class _Token:
    kind: str
    text: str
    pos: int


class _Parser:
    def __init__(
        self,
        text: str,
        quantities: Quantities,
        fail: Callable[[str, int], SpecError],
        frames: tuple[str, ...],
        joints: tuple[str, ...],
    ):
        self.text, self.quantities, self.fail = text, quantities, fail
        self.frames, self.joints = frames, joints
        self.tokens = self._tokenize(text)
        self.index = 0
        self.depth = 0  # of _factor, which every nesting (sign, parenthesis, call) passes

    def _tokenize(self, text: str) -> list[_Token]:
        tokens, pos = [], 0
        while pos < len(text):
            if text[pos:].strip() == "":
                break
            match = _TOKEN.match(text, pos)
            if not match:
                stripped = len(text[pos:]) - len(text[pos:].lstrip())
                raise self.fail(f"unexpected character {text[pos + stripped]!r}", pos + stripped)
            kind = match.lastgroup or "op"
            tokens.append(_Token(kind, match.group(kind), match.start(kind)))
            pos = match.end()
        tokens.append(_Token("end", "", len(text)))
        return tokens

    @property
    def current(self) -> _Token:
        return self.tokens[self.index]

    def _take(self, text: str | None = None) -> _Token:
        token = self.current
        if text is not None and token.text != text:
            found = f"'{token.text}'" if token.kind != "end" else "the end"
            raise self.fail(f"expected '{text}', found {found}", token.pos)
        self.index += 1
        return token

    def parse(self) -> ca.SX:
        value = self._expr()
        if self.current.kind != "end":
            raise self.fail(f"unexpected '{self.current.text}'", self.current.pos)
        return value

    def _expr(self) -> ca.SX:
        value = self._term()
        while self.current.text in ("+", "-"):
            op = self._take()
            other = self._term()
            value = self._combine(value, other, op, operator.add if op.text == "+" else operator.sub)
        return value

    def _term(self) -> ca.SX:
        value = self._factor()
        while self.current.text in ("*", "/"):
            op = self._take()
            other = self._factor()
            value = self._combine(value, other, op, operator.mul if op.text == "*" else operator.truediv)
        return value

    def _combine(self, a: ca.SX, b: ca.SX, op: _Token, f) -> ca.SX:
        if a.shape != b.shape and a.numel() != 1 and b.numel() != 1:
            raise self.fail(f"'{op.text}' of a {a.shape[0]}x{a.shape[1]} and a {b.shape[0]}x{b.shape[1]} value", op.pos)
        return f(a, b)

    def _factor(self) -> ca.SX:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.fail(f"the expression is nested too deeply (more than {MAX_DEPTH} levels)", self.current.pos)
        try:
            if self.current.text in ("-", "+"):
                op = self._take()
                value = self._factor()
                return -value if op.text == "-" else value
            return self._power()
        finally:
            self.depth -= 1

    def _power(self) -> ca.SX:
        base = self._postfix()
        if self.current.text == "^":
            self._take()
            return base ** self._factor()
        return base

    def _postfix(self) -> ca.SX:
        value = self._atom()
        while self.current.text in (".", "["):
            token = self._take()
            if token.text == ".":
                name = self._take()
                if name.text not in ("x", "y", "z") or value.numel() != 3:
                    raise self.fail(f"'.{name.text}' needs a 3-vector and one of .x .y .z", name.pos)
                value = value[("x", "y", "z").index(name.text)]
            else:
                indices = [self._index(value)]
                if self.current.text == ",":
                    self._take()
                    indices.append(self._index(value))
                self._take("]")
                if len(indices) == 1:
                    if value.shape[1] != 1:
                        raise self.fail("index a matrix with [row, column]", token.pos)
                    if indices[0] >= value.shape[0]:
                        raise self.fail(
                            f"index {indices[0]} out of range; the value has {value.shape[0]} entries", token.pos
                        )
                    value = value[indices[0]]
                else:
                    if indices[0] >= value.shape[0] or indices[1] >= value.shape[1]:
                        raise self.fail(
                            f"index [{indices[0]}, {indices[1]}] out of range for a "
                            f"{value.shape[0]}x{value.shape[1]} value",
                            token.pos,
                        )
                    value = value[indices[0], indices[1]]
        return value

    def _index(self, value: ca.SX) -> int:
        token = self._take()
        if token.kind != "number" or not token.text.isdigit():
            raise self.fail("an index must be a non-negative whole number", token.pos)
        return int(token.text)

    def _atom(self) -> ca.SX:
        token = self._take()
        if token.kind == "number":
            return ca.SX(float(token.text))
        if token.text == "(":
            value = self._expr()
            self._take(")")
            return value
        if token.kind != "name":
            found = f"'{token.text}'" if token.kind != "end" else "the end"
            raise self.fail(f"expected a number, name or '(', found {found}", token.pos)
        name = token.text
        if self.current.text == "(":
            return self._call(token)
        if name == "q":
            return self.quantities.q
        if name == "tau":
            return self.quantities.tau
        if name == "pi":
            return ca.SX(ca.pi)
        if name in self.joints:
            return self.quantities.joint(name)
        raise self.fail(
            f"unknown name '{name}'; allowed: q, tau, pi, joint names ({', '.join(self.joints)}) and functions "
            f"{', '.join(FUNCTIONS)}",
            token.pos,
        )

    def _call(self, token: _Token) -> ca.SX:
        name = token.text
        self._take("(")
        if name in ("position", "rotation"):
            frame = self._take()
            if frame.kind != "name" or frame.text not in self.frames:
                raise self.fail(f"unknown frame '{frame.text}'; available: {', '.join(self.frames)}", frame.pos)
            self._take(")")
            return self.quantities.position(frame.text) if name == "position" else self.quantities.rotation(frame.text)
        if name not in _UNARY and name not in _BINARY:
            raise self.fail(f"unknown function '{name}'; allowed: {', '.join(FUNCTIONS)}", token.pos)
        args = [self._expr()]
        while self.current.text == ",":
            self._take()
            args.append(self._expr())
        self._take(")")
        wanted = 1 if name in _UNARY else 2
        if len(args) != wanted:
            raise self.fail(f"'{name}' takes {wanted} argument{'s' if wanted > 1 else ''}, got {len(args)}", token.pos)
        if name in ("dot", "cross") and (args[0].shape != args[1].shape or (name == "cross" and args[0].numel() != 3)):
            raise self.fail(
                f"'{name}' needs two vectors of the same size{' (3)' if name == 'cross' else ''}", token.pos
            )
        return _UNARY[name](args[0]) if wanted == 1 else _BINARY[name](*args)


@register("expression")
class ExpressionTask(Task):
    """A task whose value is a user formula; A = d sigma / d q_v by ``casadi.jacobian``."""

    def compute_value(self) -> ca.SX:
        expr = self.spec.expr
        quantities = Quantities(self)
        if callable(expr):
            value = ca.SX(expr(quantities))
        elif isinstance(expr, str):
            location = self.spec.where("expr")

            def fail(message: str, pos: int) -> SpecError:
                return SpecError(
                    f"in expression of task '{self.spec.name}' at character {pos + 1}: {message}", location
                )

            robot = self.context.robot
            value = _Parser(expr, quantities, fail, robot.frame_names, robot.joint_names).parse()
        else:
            raise self.error(
                f"'expr' of task '{self.spec.name}' must be a string formula (or a callable in Python)", "expr"
            )
        value = ca.vec(value)
        self.row_names = (
            tuple(f"{self.spec.name}[{i}]" for i in range(value.shape[0])) if value.shape[0] > 1 else (self.spec.name,)
        )
        return value
