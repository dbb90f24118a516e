"""`lowthrust ARGS` in the test process: the console script's main() with its stdout/stderr captured (a few tests
run the real console script as a subprocess; the rest save its interpreter start)."""
import io
from contextlib import redirect_stderr, redirect_stdout
from types import SimpleNamespace

from cluster.cli import main


def lowthrust(*args) -> SimpleNamespace:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main([str(a) for a in args])
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())
