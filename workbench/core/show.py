r"""A CVXPY problem as the paper writes it: the objective, then each constraint under its tag.

``print(problem)`` shows CVXPY's expression tree, with every scalar wrapped in
``Promote(1000.0, (25,))`` and no equation numbers. :func:`show` renders the same
problem for a reader:

* the objective, over the variables, with their shapes;
* each constraint group under the paper's equation tag, such as (10a) or (29d), in the
  order the constructor wrote them;
* each parameter with its shape, and its current value where it is small.

It uses what the constructors carry: the names of the variables and parameters, and the
constraint groups (a mapping ``tag -> list of constraints``, such as
``DMOCProblem.constraints``). A notebook displays the result as LaTeX; a terminal prints
it as text::

    import workbench as wb
    tr = wb.build_dmoc(wb.Arm.scaled(), start=0.1, end=0.3, steps=25, dt=0.016)
    wb.show(tr)          # in a notebook: the typeset problem
    print(wb.show(tr))   # in a terminal: the same as text

Indices are shown as the code writes them (``q[1:]``, ``x[:, 0]``), so that each line
can be read beside the constructor that wrote it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from contextvars import ContextVar
from dataclasses import dataclass
from types import MappingProxyType

import cvxpy as cp
import numpy as np
from cvxpy.atoms.affine.add_expr import AddExpression
from cvxpy.atoms.affine.binary_operators import DivExpression, MulExpression, multiply
from cvxpy.atoms.affine.hstack import Hstack
from cvxpy.atoms.affine.index import index, special_index
from cvxpy.atoms.affine.promote import Promote
from cvxpy.atoms.affine.sum import Sum
from cvxpy.atoms.affine.transpose import transpose
from cvxpy.atoms.affine.unary_operators import NegExpression
from cvxpy.atoms.elementwise.abs import abs as cp_abs
from cvxpy.atoms.quad_over_lin import quad_over_lin
from cvxpy.constraints.nonpos import Inequality
from cvxpy.constraints.zero import Equality

#: Largest number of entries of a parameter whose value is shown.
SMALL = 6
#: id of a named expression -> its name, while :func:`show` renders one problem
_NAMES: ContextVar[Mapping[int, str]] = ContextVar("names", default=MappingProxyType({}))

__all__ = ["ProblemView", "show"]


@dataclass(frozen=True)
class ProblemView:
    """A rendered problem: ``str()`` gives text, notebooks show :meth:`_repr_latex_`.

    Attributes
    ----------
    sense : str
        ``"minimize"`` or ``"maximize"``.
    objective : tuple of (str, str)
        The objective as (text, LaTeX).
    variables : tuple of (str, tuple)
        Each variable's name and shape, in the order they appear in the problem (the
        objective first, then the constraints).
    groups : tuple of (str, tuple of (str, str))
        Each constraint group's tag and its constraints as (text, LaTeX).
    definitions : tuple of (str, str, str)
        Each named intermediate expression: name, text, LaTeX.
    parameters : tuple of (str, tuple, str)
        Each parameter's name, shape and value (empty where it is not small or not set),
        in the order they appear.
    """

    sense: str
    objective: tuple[str, str]
    variables: tuple[tuple[str, tuple[int, ...]], ...]
    groups: tuple[tuple[str, tuple[tuple[str, str], ...]], ...]
    definitions: tuple[tuple[str, str, str], ...]
    parameters: tuple[tuple[str, tuple[int, ...], str], ...]

    def __str__(self) -> str:
        over = ", ".join(f"{n} {_shape(s)}" for n, s in self.variables)
        lines = [f"{self.sense} {self.objective[0]}", f"  over {over}", "subject to"]
        width = max((len(_label(tag)) for tag, _ in self.groups), default=0)
        for tag, rows in self.groups:
            for text, _ in rows:
                lines.append(f"  {_label(tag):<{width}}  {text}")
        if self.definitions:
            lines.append("where")
            for name, text, _ in self.definitions:
                lines.append(f"  {name} = {text}")
        if self.parameters:
            lines.append("parameters")
            for name, shape, value in self.parameters:
                lines.append(f"  {name} {_shape(shape)}" + (f" = {value}" if value else ""))
        return "\n".join(lines)

    __repr__ = __str__

    def _repr_latex_(self) -> str:
        over = ",\\ ".join(_tex_name(n) for n, _ in self.variables)
        op = r"\min" if self.sense == "minimize" else r"\max"
        rows = [rf"{op}_{{{over}}}\quad & {self.objective[1]} \\"]
        first = True
        for tag, group in self.groups:
            for _, tex in group:
                lead = r"\text{s.t.}\quad" if first else ""
                rows.append(rf"{lead} & {tex} && \text{{{_label(tag)}}} \\")
                first = False
        for i, (name, _, tex) in enumerate(self.definitions):
            lead = r"\text{where}\quad" if i == 0 else ""
            rows.append(rf"{lead} & {_tex_name(name)} = {tex} \\")
        body = "\n".join(rows)
        shapes = ",\\ ".join(
            f"{_tex_name(n)} \\in \\mathbb{{R}}^{{{_tex_shape(s)}}}" for n, s in self.variables
        )
        params = ",\\ ".join(
            f"{_tex_name(n)} \\in \\mathbb{{R}}^{{{_tex_shape(s)}}}" + (f" = {v}" if v else "")
            for n, s, v in self.parameters
        )
        tail = rf"\\[4pt] & {shapes}" + (rf" \\ & {params}" if params else "")
        return f"$$\\begin{{aligned}}\n{body}\n{tail}\n\\end{{aligned}}$$"


def show(
    problem,
    groups: Mapping[str, Iterable[cp.Constraint]] | None = None,
    definitions: Mapping[str, cp.Expression] | None = None,
) -> ProblemView:
    r"""Render a CVXPY problem the way the paper writes it.

    Parameters
    ----------
    problem : cvxpy.Problem or a workbench problem object
        A ``cvxpy.Problem``, or an object with ``.problem`` (the ``cvxpy.Problem``) and
        ``.constraints`` (its groups, ``tag -> list of constraints``), such as what
        :func:`~workbench.build_dmoc` and :func:`~workbench.build_mmpc` return.
    groups : mapping of str to constraints, optional
        The constraint groups of a bare ``cvxpy.Problem`` by tag. Constraints of the
        problem that no group holds are listed last, under ``"other"``.
    definitions : mapping of str to cvxpy.Expression, optional
        Named intermediate expressions (``{"v": v}`` for :math:`v_k = (q_{k+1} - q_k)/h`):
        wherever the very same expression object occurs, its name is shown, and the
        definitions are listed after the constraints, each in terms of the ones before
        it. A workbench problem object's ``.definitions`` are used by default.

    Returns
    -------
    ProblemView
        Text with ``str()``; typeset LaTeX in a notebook.

    Raises
    ------
    ValueError
        If a group holds a constraint that is not in the problem, or the same constraint
        twice.
    """
    if not isinstance(problem, cp.Problem):
        if groups is None:
            groups = getattr(problem, "constraints", None)
        if definitions is None:
            definitions = getattr(problem, "definitions", None)
        problem = getattr(problem, "problem", None)
        if not isinstance(problem, cp.Problem):
            raise ValueError(
                "problem must be a cvxpy.Problem or a workbench problem object with a "
                f".problem attribute, got {type(problem).__name__}"
            )
    names: dict[int, str] = {}
    token = _NAMES.set(names)
    try:
        return _render(problem, groups or {}, definitions or {}, names)
    finally:
        _NAMES.reset(token)


def _render(problem: cp.Problem, groups, definitions, names: dict[int, str]) -> ProblemView:
    defined = []
    for name, expr in definitions.items():
        defined.append((name, _text(expr), _tex(expr)))  # in terms of the earlier names
        names[id(expr)] = name
    in_problem = {c.id: c for c in problem.constraints}
    seen: set[int] = set()
    tagged = []
    for tag, members in groups.items():
        rows = []
        for c in members:
            if c.id not in in_problem:
                raise ValueError(f"groups[{tag!r}] holds a constraint that is not in problem")
            if c.id in seen:
                raise ValueError(f"groups: a constraint is listed twice (again in {tag!r})")
            seen.add(c.id)
            rows.append((_text(c), _tex(c)))
        if rows:
            tagged.append((tag, tuple(rows)))
    rest = [c for c in problem.constraints if c.id not in seen]
    if rest:
        tagged.append(("other", tuple((_text(c), _tex(c)) for c in rest)))
    sense = "minimize" if isinstance(problem.objective, cp.Minimize) else "maximize"
    expr = problem.objective.expr
    return ProblemView(
        sense=sense,
        objective=(_text(expr), _tex(expr)),
        variables=tuple((v.name(), v.shape) for v in problem.variables()),
        groups=tuple(tagged),
        definitions=tuple(defined),
        parameters=tuple((p.name(), p.shape, _value(p)) for p in problem.parameters()),
    )


# -- pieces -------------------------------------------------------------------------------
def _label(tag: str) -> str:
    """``"10a"`` → ``"(10a)"``; a word such as ``"boundary"`` stays as it is."""
    return f"({tag})" if tag[:1].isdigit() else tag


def _shape(shape: tuple[int, ...]) -> str:
    return "scalar" if shape == () else "(" + ", ".join(map(str, shape)) + ")"


def _tex_shape(shape: tuple[int, ...]) -> str:
    return "1" if shape == () else r" \times ".join(map(str, shape))


#: Greek letters spelled out in names, typeset as letters
GREEK = {g: "\\" + g for g in ("alpha", "epsilon", "rho", "sigma", "zeta", "kappa", "eta")}


def _tex_name(name: str) -> str:
    r"""``q_alpha`` → ``q_{\alpha}``, ``epsilon`` → ``\epsilon``, ``v_start`` → ``v_{start}``."""
    head, _, sub = name.partition("_")
    head, sub = GREEK.get(head, head), GREEK.get(sub, sub)
    return f"{head}_{{{sub}}}" if sub else head


def _number(x: float) -> str:
    return f"{float(x):.4g}"


def _value(p: cp.Parameter) -> str:
    if p.value is None or np.size(p.value) > SMALL:
        return ""
    v = np.asarray(p.value, dtype=float)
    return _number(v) if v.ndim == 0 else "[" + ", ".join(_number(x) for x in v.ravel()) + "]"


def _key(key) -> str:
    """An index as the code wrote it: ``1:``, ``:-1``, ``:, 0``."""

    def one(k) -> str:
        if isinstance(k, slice):
            start = "" if k.start is None else str(int(k.start))
            stop = "" if k.stop is None else str(int(k.stop))
            step = "" if k.step in (None, 1) else f":{int(k.step)}"
            return f"{start}:{stop}{step}"
        return str(int(k)) if isinstance(k, int | np.integer) else "…"

    return ", ".join(one(k) for k in (key if isinstance(key, tuple) else (key,)))


def _leaf(e) -> bool:
    return id(e) in _NAMES.get() or isinstance(
        e, cp.Variable | cp.Parameter | cp.Constant | index | Promote
    )


def _text(e) -> str:
    """Plain text of a constraint or an expression."""
    if id(e) in _NAMES.get():
        return _NAMES.get()[id(e)]
    if isinstance(e, Equality):
        return f"{_text(e.args[0])} = {_text(e.args[1])}"
    if isinstance(e, Inequality):
        return f"{_text(e.args[0])} ≤ {_text(e.args[1])}"
    if isinstance(e, cp.Variable | cp.Parameter):
        return e.name()
    if isinstance(e, cp.Constant):
        return _constant(e, _number)
    if isinstance(e, Promote):
        return _text(e.args[0])
    if isinstance(e, index):
        base = _text(e.args[0])
        base = base if _leaf(e.args[0]) else f"({base})"
        return f"{base}[{_key(e.get_data()[1])}]"
    if isinstance(e, special_index):
        return f"{_text(e.args[0])}[…]"
    if isinstance(e, AddExpression):
        return _join(e.args, _text, " + ", " - ")
    if isinstance(e, NegExpression):
        return f"-{_wrap(e.args[0], _text)}"
    if isinstance(e, DivExpression):
        return f"{_wrap(e.args[0], _text)} / {_wrap(e.args[1], _text)}"
    if isinstance(e, multiply | MulExpression):
        sep = " * " if isinstance(e, multiply) else " @ "
        return sep.join(_wrap(a, _text) for a in e.args)
    if isinstance(e, quad_over_lin) and _is_one(e.args[1]):
        return f"sum_squares({_text(e.args[0])})"
    if isinstance(e, Sum):
        return f"sum({_text(e.args[0])})"
    if isinstance(e, cp_abs):
        return f"|{_text(e.args[0])}|"
    if isinstance(e, Hstack):
        return "hstack(" + ", ".join(_text(a) for a in e.args) + ")"
    if isinstance(e, transpose):
        return f"{_wrap(e.args[0], _text)}ᵀ"
    return f"{type(e).__name__}(" + ", ".join(_text(a) for a in e.args) + ")"


def _tex(e) -> str:
    """LaTeX of a constraint or an expression."""
    if id(e) in _NAMES.get():
        return _tex_name(_NAMES.get()[id(e)])
    if isinstance(e, Equality):
        return f"{_tex(e.args[0])} = {_tex(e.args[1])}"
    if isinstance(e, Inequality):
        return rf"{_tex(e.args[0])} \le {_tex(e.args[1])}"
    if isinstance(e, cp.Variable | cp.Parameter):
        return _tex_name(e.name())
    if isinstance(e, cp.Constant):
        return _constant(e, _tex_number)
    if isinstance(e, Promote):
        return _tex(e.args[0])
    if isinstance(e, index):
        base = _tex(e.args[0])
        base = base if _leaf(e.args[0]) else rf"\left({base}\right)"
        return f"{{{base}}}_{{[{_key(e.get_data()[1])}]}}"
    if isinstance(e, special_index):
        return f"{{{_tex(e.args[0])}}}_{{[\\dots]}}"
    if isinstance(e, AddExpression):
        return _join(e.args, _tex, " + ", " - ")
    if isinstance(e, NegExpression):
        return f"-{_wrap(e.args[0], _tex)}"
    if isinstance(e, DivExpression):
        return rf"\frac{{{_tex(e.args[0])}}}{{{_tex(e.args[1])}}}"
    if isinstance(e, multiply):
        return r"\,".join(_wrap(a, _tex) for a in e.args)
    if isinstance(e, MulExpression):
        return r"\,".join(_wrap(a, _tex) for a in e.args)
    if isinstance(e, quad_over_lin) and _is_one(e.args[1]):
        return rf"\left\| {_tex(e.args[0])} \right\|_2^2"
    if isinstance(e, Sum):
        return rf"\textstyle\sum {_wrap(e.args[0], _tex)}"
    if isinstance(e, cp_abs):
        return rf"\left| {_tex(e.args[0])} \right|"
    if isinstance(e, Hstack):
        return r"\left[" + ",\\ ".join(_tex(a) for a in e.args) + r"\right]"
    if isinstance(e, transpose):
        return f"{_wrap(e.args[0], _tex)}^T"
    name = type(e).__name__.replace("_", r"\_")
    return rf"\operatorname{{{name}}}(" + ", ".join(_tex(a) for a in e.args) + ")"


def _tex_number(x: float) -> str:
    text = _number(x)
    if "e" in text:
        mant, exp = text.split("e")
        return rf"{mant} \cdot 10^{{{int(exp)}}}"
    return text


def _constant(c: cp.Constant, fmt) -> str:
    v = np.asarray(c.value, dtype=float)
    if v.size == 1:
        return fmt(v.ravel()[0])
    if v.size <= SMALL:
        return "[" + ", ".join(fmt(x) for x in v.ravel()) + "]"
    return f"C{_shape(v.shape)}"


def _is_one(e) -> bool:
    return isinstance(e, cp.Constant) and np.size(e.value) == 1 and float(e.value) == 1.0


def _wrap(e, render) -> str:
    """``render(e)``, in parentheses unless ``e`` is a leaf, a quotient or a call."""
    if _leaf(e) or isinstance(e, quad_over_lin | Sum | cp_abs | Hstack | DivExpression):
        text = render(e)
        # a negative constant factor reads better in parentheses
        return f"({text})" if text.startswith("-") else text
    return f"({render(e)})" if render is _text else rf"\left({render(e)}\right)"


def _join(args, render, plus: str, minus: str) -> str:
    out = ""
    for i, a in enumerate(args):
        if isinstance(a, NegExpression):
            # after a minus only a sum needs parentheses: a - 0.5 * b, a - (b + c)
            inner = a.args[0]
            term = _wrap(inner, render) if isinstance(inner, AddExpression) else render(inner)
            sign = minus
        else:
            term, sign = render(a), plus
            if term.startswith("-") and i:
                term, sign = term[1:], minus
        out += (sign.strip() if i == 0 and sign == minus else sign if i else "") + term
    return out
