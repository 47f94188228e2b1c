import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault("MAVLINK20", "1")


@pytest.fixture()
def fc():
    """The FC's node on fake links and a fake clock (tests/fake_fc.py), one step in, nothing read."""
    from fake_fc import FakeFC
    f = FakeFC()
    f.step(1)
    f.new()
    return f
