"""The native module through Python (outside Blender)."""
import sys

from reenact import native


def test_native_loads_and_computes():
    assert native.available(), native.status()
    assert native.require().selftest_residual() < 1e-9


def test_built_for_this_python():
    assert native.require().python_version == "%d.%d" % sys.version_info[:2]
