import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault("MAVLINK20", "1")

# matplotlib builds its font cache on its first import in a fresh HOME, running `fc-list`: done
# here, before any test, so that a test drawing a figure does not start that process itself
# (the fixture below refuses processes to unmarked tests)
import matplotlib  # noqa: E402
matplotlib.use("Agg")
import matplotlib.font_manager  # noqa: E402,F401


@pytest.fixture()
def fc():
    """The FC's node on fake links and a fake clock (tests/fake_fc.py), one step in, nothing read."""
    from fake_fc import FakeFC
    f = FakeFC()
    f.step(1)
    f.new()
    return f


# The layers of the suite (pyproject.toml registers the markers; scripts/test --quick runs what is
# neither): a test that starts a process must say so, or the quick layer would not stay quick.
# Every subprocess a test starts goes through Popen; one started by a test not marked `process`
# fails that test with the reason.
@pytest.fixture(autouse=True)
def _processes_are_marked(request, monkeypatch):
    if request.node.get_closest_marker("process") is not None:
        return
    import multiprocessing.process
    import subprocess

    def refuse(self, *args, **kwargs):
        raise AssertionError(f"{request.node.nodeid} starts a process but is not marked "
                             "@pytest.mark.process (tests/conftest.py)")
    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", refuse)
