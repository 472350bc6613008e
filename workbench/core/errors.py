"""Exceptions raised by the workbench.

Bad input is always a :class:`ValueError` (or a subclass) that names the argument; an
argument of the wrong type raises :class:`ArgumentTypeError`, both a TypeError and a
ValueError. A solver that does not reach an optimum raises :class:`SolveError`, which
carries the solver's status and a hint; an infeasible problem raises
:class:`InfeasibleError`, which is both a :class:`SolveError` and a :class:`ValueError`,
because the cause is an infeasible set of bounds or targets that the caller chose.
"""

from __future__ import annotations


class SolveError(RuntimeError):
    """The solver did not return an optimal solution.

    Attributes
    ----------
    status : str
        The CVXPY status string, e.g. ``"infeasible"`` or ``"solver_error"``.
    hint : str
        What to change to make the problem solvable.
    """

    def __init__(self, message: str, status: str, hint: str = "") -> None:
        self.status = status
        self.hint = hint
        text = f"{message} (status: {status})"
        if hint:
            text += f". Hint: {hint}"
        super().__init__(text)


class InfeasibleError(SolveError, ValueError):
    """The problem has no feasible point for the given bounds, targets or positions."""


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type: a bool or a string where a number is meant.

    It is a :class:`TypeError` (the type is wrong) and a :class:`ValueError` (it is bad
    input, so that ``except ValueError`` catches every refused argument).
    """
