"""qpbenchmark's four settings (default, high, mid and low accuracy) taken from qpbenchmark itself:
each backend's parameters (its ``SolverSettings``) and the tolerances a solution is validated
against (primal residual, dual residual, duality gap; its ``Tolerance``), so that no second copy of
its definitions lives here. qpbenchmark is in the ``bench`` extra; without it only "default" runs,
at pbdqp's own settings, and the validation against qpbenchmark's tolerances is not made.
pbdqp's own backends (``active_set``, ``proxsuite``) have no qpbenchmark settings: they run at
pbdqp's settings in every settings (said in the report).
"""

from __future__ import annotations

from functools import lru_cache

#: qpbenchmark's settings, in the order of its reports
SETTINGS = ("default", "high_accuracy", "mid_accuracy", "low_accuracy")


def available() -> bool:
    """Whether qpbenchmark imports (the ``bench`` extra)."""
    try:
        import qpbenchmark.test_set  # noqa: F401
    except ImportError:
        return False
    return True


@lru_cache(maxsize=1)
def _definitions():
    """qpbenchmark's (solver settings, tolerances) per settings name: its TestSet's own definitions."""
    from qpbenchmark.test_set import TestSet

    class _Definitions(TestSet):  # a test set without problems: only its definitions are read
        description, title, sparse_only = "pbdqp step problems", "pbdqp", False

        def __iter__(self):
            return iter(())

    defs = _Definitions()
    return defs.solver_settings, defs.tolerances


def check_settings(names) -> list[str]:
    """The settings to run (default: ["default"]); a ValueError names an unknown one, or asks for
    qpbenchmark when a settings other than "default" is asked without it."""
    names = ["default"] if names is None else list(names)
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        raise ValueError(f"unknown settings {', '.join(unknown)}; qpbenchmark's are {', '.join(SETTINGS)}")
    if set(names) - {"default"} and not available():
        raise ValueError(f"the settings {', '.join(n for n in names if n != 'default')} are qpbenchmark's: "
                         'pip install "pbdqp[bench]" (qpbenchmark) to run them')
    return names


def backend_settings(solver: str, settings: str) -> dict:
    """The parameters qpbenchmark gives ``solver`` in ``settings`` ({} without qpbenchmark, or for a
    backend it does not know: pbdqp's own settings then apply)."""
    if not available():
        return {}
    solver_settings, _ = _definitions()
    chosen = solver_settings[settings]
    return dict(chosen[solver]) if solver in chosen.IMPLEMENTED_SOLVERS else {}


def tolerances(settings: str):
    """qpbenchmark's (primal, dual, gap) tolerances of ``settings``, or None without qpbenchmark."""
    if not available():
        return None
    _, tol = _definitions()
    return tol[settings].primal, tol[settings].dual, tol[settings].gap
