"""pbdqp's command line run in the test's own process, as a user's shell would run it.

``python -m pbdqp ARGS`` in a subprocess pays an interpreter start, pbdqp's import and the compiled
kernels' cache load on every call (4–6 s here) and learns the task again; in the test's process
those are paid once (the learning too: :func:`learned.learning_shared`). :func:`run_cli` calls :func:`pbdqp.cli.main` with stdout and stderr captured
and the warnings shown on stderr as a fresh interpreter shows them (pytest's own warning capture
and its ``error`` filters left out), so the output tested is what the user reads. The installed
entry point itself is tested by the few tests that still start a process (tests/test_cli.py).
"""

import contextlib
import io
import subprocess
import sys
import warnings

from pbdqp import cli

from learned import learning_shared


def _show(message, category, filename, lineno, file=None, line=None):
    """Warnings written to sys.stderr as the interpreter's default hook writes them."""
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def run_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """``pbdqp ARGS`` (strings) in this process, in folder ``cwd``: its exit code, stdout and stderr."""
    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        stack.enter_context(learning_shared())  # each task's demonstrations learned once per test process
        stack.enter_context(warnings.catch_warnings())
        warnings.resetwarnings()  # an interpreter's default filters: deprecations hidden, the rest shown once
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)
        warnings.showwarning = _show
        try:
            code = cli.main(argv)
        except SystemExit as exc:  # argparse's own errors and --help
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    return subprocess.CompletedProcess(["pbdqp", *argv], code, out.getvalue(), err.getvalue())
