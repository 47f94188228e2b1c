"""Section 4.2 end to end: ISMC, ASMC and H-infinity on the rose through real processes."""
import math

import pytest

from e2e_helpers import fly

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

DURATION = 25.0


@pytest.fixture(scope="module")
def rose_run(tmp_path_factory):
    return fly(tmp_path_factory.mktemp("rose"), "paper_rose", ["ISMC", "ASMC", "HINF"], DURATION,
               (12.0, 18.0))


def test_same_schema_as_the_circle(rose_run):
    out, res, _ = rose_run
    assert set(res["controllers"]) == {"ISMC", "ASMC", "HINF"}
    for c, r in res["controllers"].items():
        for grp in ("attitude", "altitude", "translation"):
            assert set(r[grp]) == {"IAE", "ISE", "ITAE", "ITSE"}
            assert all(math.isfinite(v) for v in r[grp].values())
        for k in ("energy", "simulated_seconds", "wall_seconds", "real_time_factor"):
            assert math.isfinite(r[k])
        assert r["exit_codes"] == {"sitl": 0, "fc": 0}
    for f in ("fig7_paths_3d.png", "fig8_attitude.png", "asmc_gains.png", "report.md"):
        assert (out / f).exists()
    assert "Table 5" in (out / "report.md").read_text()


def test_comparators_track_the_rose(rose_run):
    _, res, _ = rose_run
    for c, r in res["controllers"].items():
        k = r["checks"]
        assert k["max_position_error_after_10s"] < 0.5, c
        assert k["max_position_error_after_10s_outside_gusts"] < 0.2, c
    ag = res["controllers"]["ASMC"]["checks"]["adaptive_gain"]
    assert ag["z"]["max"] > 0        # the adaptive gain is streamed and moves
    E = {c: r["energy"] for c, r in res["controllers"].items()}
    assert E["ISMC"] > max(E["ASMC"], E["HINF"])
