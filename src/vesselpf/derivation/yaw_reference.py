"""Exact symbolic derivation of C_r (Condition 1), r_d (``COG-eq:rdgl``) and its known derivative.

The guidance functions of :mod:`vesselpf.model.guidance` are evaluated on sympy symbols and differentiated along the
closed-loop vector field in which the unknown true current is replaced by its estimate (the only unknown in the
loop). That is the paper's construction, coordinate-free:

* psi_d' = A0 + A1 r: the heading reference depends on r only through v_r' = X(u_r) r + Y(u_r) v_r, so
  psi~' = C_r r - A0 with C_r = 1 - A1 (Condition 1) and r_d = A0 / C_r (``COG-eq:rdgl``);
* the acceleration feedforward of ``COG-eq:tau_rgl`` is the same total derivative of r_d, taken with the known
  signals only: position rates from R(psi) nu_r + V_hat, the observer's V_hat' and the known part of V_hat''.

The derivation is staged, so that the generated code grows linearly with the guidance: every intermediate
(cos gamma_p, x_b/p, Delta, V_N_hat, u_td^2, g, psi_d, theta', ...) is a symbol bound, in evaluation order, to an
expression of the arguments and earlier symbols (:class:`Tape`), and the time derivative D follows the chain rule
through those symbols, binding the derivative of each one as a new symbol (:class:`FlowDerivative`, forward-mode
differentiation). The rates are affine in r and no intermediate depends on r, so D = D0 + r D1, D0 along the rates
at r = 0 and D1 along their coefficients of r: A0 = D0 psi_d = psi_d'|_{r=0} and A1 = D1 psi_d = d(psi_d')/dr.
r_d' is D r_d along the full rates: D applied to the first-derivative symbols gives the second derivatives it needs.

Run ``python -m vesselpf.derivation.yaw_reference`` to regenerate :mod:`vesselpf.model.yaw_terms` (checked in).
"""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import sympy as sp
from sympy.codegen.ast import Assignment, CodeBlock
from sympy.printing.precedence import PRECEDENCE
from sympy.printing.pycode import PythonCodePrinter

from ..model import guidance
from ..model.plant import kinematics

#: arguments of the generated function, in order
ARGUMENTS = (
    "xp",
    "yp",
    "gam",
    "kap",
    "dkap",  # path point at theta and dkappa/dtheta
    "x",
    "y",
    "psi",
    "u",
    "v",
    "r",
    "du",  # pivot-point motion; du = u_r' predicted from the applied tau_u
    "Vx",
    "Vy",
    "dVx",
    "dVy",
    "ddVx",
    "ddVy",  # observer: estimate, rate, known part of the second derivative
    "u_rd",
    "mu",
    "k_delta",
    "aX",
    "bX",
    "aY",
    "bY",
)
#: outputs of the generated function, in order
OUTPUTS = ("x_bp", "y_bp", "delta", "VT", "VN", "g", "psi_d", "theta_dot", "C_r", "r_d", "r_d_dot")
#: arguments that are constant along the flow
CONSTANTS = ("u_rd", "mu", "k_delta", "aX", "bX", "aY", "bY")
#: arguments that must appear only after differentiation (r: no algebraic loop in r_d; the others: rates of rates)
LATE = ("r", "dkap", "du", "ddVx", "ddVy")


class Tape:
    """A straight-line program under construction: symbols bound, in evaluation order, to expressions of earlier ones.

    It is also the ``ops`` namespace of :mod:`vesselpf.model.guidance`: each distinct cos, sin, sqrt or atan is bound
    to one symbol (its argument too), so that derivatives refer to these values instead of repeating them.
    """

    FUNCTIONS = {"cos": sp.cos, "sin": sp.sin, "sqrt": sp.sqrt, "atan": sp.atan}

    def __init__(self):
        self.definitions: dict[sp.Symbol, sp.Expr] = {}
        self.order: dict[sp.Symbol, int] = {}  # 0 for values, > 0 for what holds a derivative
        self.calls: dict[tuple[str, sp.Expr], sp.Symbol] = {}  # (function, argument atom) -> symbol
        self.call_of: dict[sp.Symbol, tuple[str, sp.Expr]] = {}  # the inverse
        self.unnamed: set[sp.Symbol] = set()  # the symbols of calls, until :meth:`name` gives them a name
        self.arguments: dict[sp.Expr, sp.Symbol] = {}  # the symbol bound to each compound argument of a call

    def bind(self, name: str, expr, derivative: bool = False):
        """``expr`` as a symbol of the program: a new one called ``name``, or ``expr`` itself if it is an atom."""
        expr = sp.sympify(expr)
        if expr.is_Atom:
            return expr
        symbol = sp.Symbol(name, real=True)
        assert name not in ARGUMENTS and symbol not in self.definitions, name
        self.definitions[symbol] = expr
        self.order[symbol] = max((self.order.get(s, 0) for s in expr.free_symbols), default=0) + derivative
        return symbol

    def name(self, name: str, expr):
        """Like :meth:`bind`, but the symbol of a call not named yet takes the name ``name`` (``delta = sqrt(...)``)."""
        expr = sp.sympify(expr)
        return self._rename(expr, name) if expr in self.unnamed else self.bind(name, expr)

    def _rename(self, old: sp.Symbol, name: str) -> sp.Symbol:
        """Give the call symbol ``old`` the name ``name`` everywhere in the program."""
        new = sp.Symbol(name, real=True)
        assert name not in ARGUMENTS and new not in self.definitions, name
        swap = {old: new}
        self.definitions = {swap.get(s, s): e.xreplace(swap) for s, e in self.definitions.items()}
        self.order[new] = self.order.pop(old)
        self.calls = {(f, a.xreplace(swap)): swap.get(s, s) for (f, a), s in self.calls.items()}
        self.call_of = {s: f_a for f_a, s in self.calls.items()}
        self.arguments = {a.xreplace(swap): swap.get(s, s) for a, s in self.arguments.items()}
        self.unnamed.discard(old)
        return new

    def call(self, function: str, argument):
        """The symbol of ``function(argument)``, bound at its first use."""
        argument = sp.sympify(argument)
        if not argument.is_Atom:
            if argument not in self.arguments:
                self.arguments[argument] = self.bind(f"w{len(self.arguments) + 1}", argument)
            argument = self.arguments[argument]
        key = (function, argument)
        if key not in self.calls:
            symbol = self.bind(f"{function}_{argument}", self.FUNCTIONS[function](argument))
            self.calls[key], self.call_of[symbol] = symbol, key
            self.unnamed.add(symbol)
        return self.calls[key]

    def cos(self, x):
        return self.call("cos", x)

    def sin(self, x):
        return self.call("sin", x)

    def sqrt(self, x):
        return self.call("sqrt", x)

    def atan(self, x):
        return self.call("atan", x)

    def slope(self, symbol: sp.Symbol):
        """f'(a) for the symbol of a call f(a), written with the program's symbols."""
        function, a = self.call_of[symbol]
        return {
            "cos": lambda: -self.sin(a),
            "sin": lambda: self.cos(a),
            "sqrt": lambda: 1 / (2 * symbol),
            "atan": lambda: 1 / (1 + a**2),
        }[function]()

    def expanded(self, expr):
        """``expr`` with every symbol of the program replaced by its definition, recursively."""
        full: dict[sp.Symbol, sp.Expr] = {}
        for symbol, definition in self.definitions.items():
            full[symbol] = definition.xreplace(full)
        return sp.sympify(expr).xreplace(full)


class FlowDerivative:
    """Total time derivative along a vector field, by the chain rule through the symbols of a :class:`Tape`.

    ``rates`` maps each moving argument to its rate; the other arguments must be :data:`CONSTANTS`. The derivative
    of a program symbol is bound once, as ``prefix + name``, to the derivative of its definition.
    """

    def __init__(self, tape: Tape, rates: dict, prefix: str):
        self.tape, self.rates, self.prefix = tape, rates, prefix
        self.known: dict[sp.Symbol, sp.Expr] = {}

    def __call__(self, expr):
        """D expr: the sum over its symbols s of d expr/d s times D s."""
        total = sp.Integer(0)
        for symbol in sorted(sp.sympify(expr).free_symbols, key=sp.default_sort_key):
            rate = self.of(symbol)
            if rate != 0:
                total += sp.diff(expr, symbol) * rate
        return total

    def of(self, symbol: sp.Symbol):
        """D symbol: an argument's rate, 0 for a constant, or the bound derivative of a program symbol."""
        if symbol in self.rates:
            return self.rates[symbol]
        if symbol not in self.tape.definitions:
            assert symbol.name in CONSTANTS, f"{symbol} must not appear before differentiation"
            return sp.Integer(0)
        if symbol not in self.known:
            if symbol in self.tape.call_of:  # f(a)' = f'(a) a'
                rate = self.tape.slope(symbol) * self.of(self.tape.call_of[symbol][1])
            else:
                rate = self(self.tape.definitions[symbol])
            self.known[symbol] = self.tape.bind(self.prefix + symbol.name, rate, derivative=True)
        return self.known[symbol]


class AffineFlowDerivative(FlowDerivative):
    """D along rates affine in r: D = D0 + r D1 on the values (free of r), D0 and D1 taken once and shared.

    ``d0`` differentiates along the rates at r = 0 (symbols ``d0_*``), ``d1`` along their coefficients of r
    (``d1_*``); everything else (the derivatives of derivatives) along the full rates (``d_*``).
    """

    def __init__(self, tape: Tape, rates: dict, r: sp.Symbol):
        assert all(sp.diff(rate, r, 2) == 0 for rate in rates.values()), "the rates must be affine in r"
        super().__init__(tape, rates, "d_")
        self.r = r
        self.d0 = FlowDerivative(tape, {z: rate.subs(r, 0) for z, rate in rates.items()}, "d0_")
        self.d1 = FlowDerivative(tape, {z: sp.diff(rate, r) for z, rate in rates.items()}, "d1_")

    def of(self, symbol: sp.Symbol):
        if self.tape.order.get(symbol, -1) == 0 and symbol not in self.known:
            rate = self.d0.of(symbol) + self.r * self.d1.of(symbol)
            self.known[symbol] = self.tape.bind(self.prefix + symbol.name, rate, derivative=True)
        return super().of(symbol)


def staged_guidance(S, tape: Tape) -> SimpleNamespace:
    """The values of :func:`guidance.guidance`, the update law and the pivot point's velocity, named in order."""
    x_bp, y_bp = map(tape.name, ("x_bp", "y_bp"), guidance.path_errors(S.x, S.y, S.xp, S.yp, S.gam, tape))
    delta = tape.name("delta", guidance.look_ahead(x_bp, y_bp, S.mu, tape))
    VT, VN = map(tape.name, ("VT", "VN"), guidance.current_in_path_frame(S.Vx, S.Vy, S.gam, tape))
    utd_sq = tape.name("utd_sq", guidance.total_desired_speed_sq(S.u_rd, S.v))
    g = tape.name("g", guidance.current_compensation(y_bp, delta, VN, utd_sq, tape))
    psi_d = tape.name("psi_d", guidance.desired_heading(S.gam, S.v, S.u_rd, y_bp, g, delta, tape))
    theta_dot = tape.name("theta_dot", guidance.theta_rate(S.u, S.v, S.psi, S.gam, x_bp, VT, S.k_delta, tape))
    xdot, ydot = map(tape.name, ("xdot", "ydot"), kinematics(S.u, S.v, S.psi, S.Vx, S.Vy, tape))
    staged = SimpleNamespace(**{n: value for n, value in locals().items() if n not in ("S", "tape")})
    check_staging(S, tape, staged)
    return staged


def check_staging(S, tape: Tape, staged: SimpleNamespace) -> None:
    """Assert that the staged quantities are, expanded, the very expressions of :func:`guidance.guidance`."""
    direct = guidance.guidance(S.xp, S.yp, S.gam, S.x, S.y, S.v, S.Vx, S.Vy, S.u_rd, S.mu, ops=sp)
    staged_values = (staged.x_bp, staged.y_bp, staged.delta, staged.VT, staged.VN, staged.g, staged.psi_d)
    for name, value, expr in zip(OUTPUTS, staged_values, direct):
        assert tape.expanded(value) == expr, f"the staged {name} differs from guidance.guidance"


def flow_rates(S, tape: Tape, q: SimpleNamespace) -> dict:
    """The rate of each moving argument along the known closed-loop vector field (module docstring)."""
    X = tape.bind("X", S.aX * S.u + S.bX)  # v_r' = X(u_r) r + Y(u_r) v_r
    Y = tape.bind("Y", S.aY * S.u + S.bY)
    return {
        S.xp: tape.cos(S.gam) * q.theta_dot,
        S.yp: tape.sin(S.gam) * q.theta_dot,
        S.gam: S.kap * q.theta_dot,
        S.kap: S.dkap * q.theta_dot,
        S.x: q.xdot,
        S.y: q.ydot,
        S.psi: S.r,
        S.u: S.du,
        S.v: X * S.r + Y * S.v,
        S.Vx: S.dVx,
        S.Vy: S.dVy,
        S.dVx: S.ddVx,
        S.dVy: S.ddVy,
    }


def derive():
    """Return (the program, {output name: its symbol in the program})."""
    S = SimpleNamespace(**{name: sp.Symbol(name, real=True) for name in ARGUMENTS})
    tape = Tape()
    q = staged_guidance(S, tape)
    d = AffineFlowDerivative(tape, flow_rates(S, tape, q), S.r)
    A0 = d.d0.of(q.psi_d)  # psi_d'|_{r=0}
    A1 = d.d1.of(q.psi_d)  # d(psi_d')/dr: psi_d' = A0 + A1 r
    for definition in tape.definitions.values():  # the values, A0, A1 and what they need
        for late in LATE:
            assert getattr(S, late) not in definition.free_symbols, f"{late} must not appear before differentiation"
    C_r = tape.bind("C_r", 1 - A1)
    r_d = tape.bind("r_d", A0 / C_r)
    r_d_dot = tape.bind("r_d_dot", d(tape.definitions[r_d]), derivative=True)  # D r_d along the full rates
    outputs = {name: getattr(q, name) for name in OUTPUTS[:8]}
    outputs.update(C_r=C_r, r_d=r_d, r_d_dot=r_d_dot)
    return tape, outputs


class FloatPrinter(PythonCodePrinter):
    """Python code that CPython runs faster with the same values: float constants, small powers multiplied out."""

    def _print_Integer(self, expr):
        return f"{int(expr)}.0"  # an int operand costs a conversion on every use

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 1 <= abs(exp) <= 3:
            factors = "*".join([self.parenthesize(base, PRECEDENCE["Mul"], strict=True)] * abs(int(exp)))
            return f"({factors})" if exp > 0 else f"1.0/({factors})"
        return super()._print_Pow(expr, rational)


HEADER = '''"""GENERATED by ``python -m vesselpf.derivation.yaw_reference``: do not edit.

Straight-line ``math`` code for the guidance of ``COG-eq:psidgl``, the update law ``COG-eq:teta``, C_r of
Condition 1, r_d of ``COG-eq:rdgl`` and the known part of dr_d/dt (feedforward of ``COG-eq:tau_rgl``), obtained
by exact symbolic differentiation of :mod:`vesselpf.model.guidance` (see :mod:`vesselpf.derivation.yaw_reference`).

Staged: the values first (cos_gam, x_bp, delta, ..., psi_d, theta_dot; w1, w2, ...: arguments of the functions),
then their time derivatives by the chain rule (d0_*: along the flow at r = 0, d1_*: the coefficients of r, so
psi_d' = d0_psi_d + r d1_psi_d), then the total derivatives d_* of those that r_d_dot needs; t0, t1, ... hold
common subexpressions.
"""
from math import atan, cos, sin, sqrt
from typing import NamedTuple


class YawTerms(NamedTuple):
    """Guidance quantities and yaw-rate reference at one instant."""

{fields}


def yaw_terms({args}):
    """Evaluate every output of :class:`YawTerms`; arguments as in ``derivation.yaw_reference.ARGUMENTS``."""
'''


def needed(tape: Tape, outputs) -> list[tuple[sp.Symbol, sp.Expr]]:
    """The assignments of the program that the outputs depend on, in program order."""
    live = set(outputs)
    for symbol, definition in reversed(tape.definitions.items()):
        if symbol in live:
            live |= definition.free_symbols
    return [(s, e) for s, e in tape.definitions.items() if s in live]


def straight_line(tape: Tape, outputs, optimizations="basic") -> list[tuple[sp.Symbol, sp.Expr]]:
    """The assignments computing ``outputs``, after common-subexpression elimination across the program.

    The outputs must be symbols of the program, which keep their names (CSE temporaries are t0, t1, ...).
    """
    block = CodeBlock(*(Assignment(s, e) for s, e in needed(tape, outputs)))
    block = block.cse(symbols=sp.numbered_symbols("_t"), optimizations=optimizations)
    assignments = without_copies([(a.lhs, a.rhs) for a in block.args], set(outputs))
    temporaries = [s for s, _ in assignments if s.name.startswith("_t")]
    names = {s: sp.Symbol(f"t{i}", real=True) for i, s in enumerate(temporaries)}
    assert not set(names.values()) & set(tape.definitions), "a program symbol is named like a CSE temporary"
    return [(names.get(s, s), e.xreplace(names)) for s, e in assignments]


def without_copies(assignments, keep: set) -> list[tuple[sp.Symbol, sp.Expr]]:
    """The assignments without those of one symbol to another (a = b): a temporary b takes the name a, else a -> b."""
    swap: dict[sp.Symbol, sp.Symbol] = {}
    for lhs, rhs in assignments:
        rhs = rhs.xreplace(swap)
        if isinstance(rhs, sp.Symbol):
            assert rhs.name.startswith("_t") or lhs not in keep, f"output {lhs} is a copy of {rhs}"
            if rhs.name.startswith("_t"):
                swap[rhs] = lhs
            else:
                swap[lhs] = rhs
    return [(swap.get(s, s), e.xreplace(swap)) for s, e in assignments if not isinstance(e.xreplace(swap), sp.Symbol)]


def reuse(assignments) -> list[tuple[sp.Symbol, sp.Expr]]:
    """The assignments with earlier values put into later right-hand sides: subtrees, and parts of sums and products."""
    earlier: dict[sp.Expr, sp.Symbol] = {}
    result = []
    for lhs, rhs in assignments:
        rhs = _reuse(rhs, earlier)
        result.append((lhs, rhs))
        earlier.setdefault(rhs, lhs)
    return result


def _reuse(expr, earlier: dict):
    """``expr`` rebuilt bottom-up with each part equal to an earlier value replaced by its symbol (largest first)."""
    if expr.is_Atom:
        return expr
    expr = expr.func(*(_reuse(a, earlier) for a in expr.args))
    while expr not in earlier and expr.func in (sp.Add, sp.Mul):
        args = set(expr.args)
        parts = [e for e in earlier if e.func == expr.func and set(e.args) < args]
        if not parts:
            return expr
        part = max(parts, key=lambda e: (len(e.args), sp.default_sort_key(e)))
        expr = expr.func(earlier[part], *(args - set(part.args)))
    return earlier.get(expr, expr)


def recomputed(assignments) -> list[str]:
    """The assignments whose right-hand side contains an earlier one's (as a subtree, or part of a sum or product)."""
    earlier: dict[sp.Expr, sp.Symbol] = {}
    found = []
    for lhs, rhs in assignments:
        for node in sp.preorder_traversal(rhs):
            if node.is_Atom:
                continue
            for expr, symbol in earlier.items():
                same = node == expr
                part = node.func in (sp.Add, sp.Mul) and node.func == expr.func and set(expr.args) < set(node.args)
                if same or part:
                    found.append(f"{lhs} = {rhs} recomputes {symbol} = {expr}")
        earlier[rhs] = lhs
    return found


def generate() -> str:
    """Source text of :mod:`vesselpf.model.yaw_terms`."""
    tape, outputs = derive()
    assignments = reuse(straight_line(tape, [outputs[n] for n in OUTPUTS]))
    assert not recomputed(assignments), recomputed(assignments)
    printer = FloatPrinter({"fully_qualified_modules": False, "standard": "python3"})
    lines = [HEADER.format(fields="\n".join(f"    {n}: float" for n in OUTPUTS), args=", ".join(ARGUMENTS))]
    for symbol, expr in assignments:
        lines.append(f"    {symbol} = {printer.doprint(expr)}\n")
    lines.append(f"    return YawTerms({', '.join(str(outputs[n]) for n in OUTPUTS)})\n")
    return "".join(lines)


def target() -> Path:
    return Path(__file__).resolve().parents[1] / "model" / "yaw_terms.py"


def main(argv=None) -> int:
    text = generate()
    if argv and "--check" in argv:
        same = target().read_text() == text
        print("yaw_terms.py is up to date" if same else "yaw_terms.py differs from a fresh derivation")
        return 0 if same else 1
    target().write_text(text)
    print(f"wrote {target()} ({text.count(chr(10))} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
