import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.normpath(os.path.join(ROOT, "..", "shared"))
sys.path[:0] = [os.path.join(ROOT, "addon"), ROOT]  # the add-on, and cli/ demo/ bench/


@pytest.fixture
def shared_data():
    """Path to ../shared/data, or skip with a message when it is absent."""
    path = os.path.join(SHARED, "data")
    if not os.path.isdir(path):
        pytest.skip(f"../shared/data not found at {path}")
    return path
