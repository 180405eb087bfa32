"""Operators only: thin over blender/ and core/. Every operator reports a failure the same way
(`reported`): one ERROR line in Blender's status bar and CANCELLED, never a traceback (that only
with REENACT_DEBUG, i.e. `./reenact --debug`)."""
import functools
import os
import traceback

from .. import native
from ..core.errors import ReenactError

# native errors (bad arguments, a clip that does not open) are ValueError / RuntimeError
REPORTED = (ReenactError, ValueError, RuntimeError, native.NativeMissing)


def one_line(exc):
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def run_reported(op, fn):
    """fn() for operator `op`; an error becomes one report line and {'CANCELLED'}."""
    try:
        return fn()
    except REPORTED as exc:
        if os.environ.get("REENACT_DEBUG"):
            traceback.print_exc()
        op.report({'ERROR'}, one_line(exc))
        return {'CANCELLED'}


def reported(method):
    """Decorator for an operator's execute(self, context) or invoke(self, context, event):
    run_reported around it. (Blender checks the argument count, so the wrapper keeps it.)"""
    if method.__code__.co_argcount == 3:
        @functools.wraps(method)
        def run(self, context, event):
            return run_reported(self, lambda: method(self, context, event))
    else:
        @functools.wraps(method)
        def run(self, context):
            return run_reported(self, lambda: method(self, context))
    return run
