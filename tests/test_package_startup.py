"""The package's lazy names and the command line's deferred ``scipy.stats``.

Each check runs in a fresh interpreter: the test process has imported everything.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest


def _run(code: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_import_workbench_imports_nothing_heavy_and_every_name_resolves():
    out = _run(
        """
        import importlib, sys
        import workbench as wb
        print("heavy", [m for m in ("cvxpy", "scipy", "matplotlib") if m in sys.modules])
        # no submodule is named sweep: wb.sweep is the function, whatever is imported first
        import workbench.cli.sweep
        from workbench import sweep
        from workbench.sweeps import sweep as the_function
        assert wb.sweep is sweep is the_function, wb.sweep
        for name in wb.__all__:
            module = importlib.import_module("workbench." + wb._EXPORTS[name])
            assert getattr(wb, name) is getattr(module, name), name
        assert set(wb.__all__) <= set(dir(wb))
        print("report", wb.report.__name__)
        """
    )
    assert "heavy []" in out
    assert "report workbench.report" in out


def test_an_unknown_name_is_an_attribute_error():
    import workbench as wb

    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        wb.no_such_name  # noqa: B018


def test_the_command_line_defers_scipy_stats_and_every_name_still_works():
    out = _run(
        """
        import math, sys
        import workbench.__main__  # imports CVXPY with scipy.stats deferred
        print("deferred", "scipy.stats._stats_py" not in sys.modules)
        atom = sys.modules["cvxpy.atoms.quantum_rel_entr"]  # the module, not the atom
        if hasattr(atom, "entropy"):  # CVXPY up to 1.9.3 imports it from scipy.stats
            assert math.isclose(atom.entropy([0.5, 0.5]), math.log(2), rel_tol=1e-15)
        from scipy.stats import norm
        assert norm.cdf(0.0) == 0.5
        import scipy.stats
        h = -(0.25 * math.log(0.25) + 0.75 * math.log(0.75))
        assert math.isclose(scipy.stats.entropy([0.25, 0.75]), h, rel_tol=1e-12)
        print("real", type(sys.modules["scipy.stats"]).__name__)
        """
    )
    assert "deferred True" in out
    assert "real module" in out


def test_deferring_is_a_no_op_once_scipy_stats_is_imported():
    import scipy.stats

    from workbench.cli.startup import defer_scipy_stats

    assert defer_scipy_stats() is False
    assert sys.modules["scipy.stats"] is scipy.stats


def test_the_package_and_a_notebook_function_that_uses_it_pickle_with_dill():
    """otter and the grader pickle a notebook's functions with their globals (dill).

    In a fresh interpreter, as the grader's child: the package is a plain module (no
    module class of its own), which dill pickles by name when installed and by its
    namespace in a checkout; either way a function using ``wb`` comes back working.
    """
    pytest.importorskip("dill")
    out = _run(
        """
        import types
        import dill
        import workbench as wb
        assert type(wb) is types.ModuleType
        tr = wb.build_dmoc(wb.Arm.scaled(), start=0.1, end=0.3, steps=25, dt=0.016)
        def scenario_modes():
            return wb.paper_scenario().n_modes
        again = dill.loads(dill.dumps(scenario_modes, recurse=True))
        print("modes", again(), dill.loads(dill.dumps(wb)) is wb)
        """
    )
    assert "modes 15 True" in out
