"""A real fc process flown through every microservice by a deterministic script (tests/fc_scenario.py)
says exactly what it said when the trace was recorded (tests/data/fc_scenario.json.gz): the same
GCS messages in the same order, the same HIL answers, the same truth log. Recorded before the
autopilot was split into a commander and services (which it passed unchanged), then again when
CTRL gained its t_end field (the only difference: that field), and when the FC took PX4's identity
and mode layout (modes, takeoff altitudes, mission progress and home as PX4 clients expect them;
the script's mode requests in PX4's layout), and when the airframe's parameters came
(fc/airframe.py: only the 34 new parameters' PARAM_VALUEs and the counts differed) and the
estimator's (fc/estimation.py: its 10 parameters' likewise), FC_CTRL_RATE's (the control
clock: its PARAM_VALUE and the counts) EST_GYRO_CAL's likewise, and
the thrust model's (MOT_MODEL, THR_MDL_FAC) and EST_TRUTH's likewise. Record it again only for a change
meant to change what the FC says, and say so in the commit."""
import pytest
import gzip
import json
import os

import fc_scenario


@pytest.mark.process
def test_the_fc_says_what_it_said_before():
    with gzip.open(os.path.join(os.path.dirname(__file__), "data", "fc_scenario.json.gz"), "rt") as f:
        old = json.load(f)
    new = fc_scenario.run()
    diffs = fc_scenario.compare(old, new)
    assert not diffs, "\n".join(diffs) + "\n" + new["fc_stdout"][-2000:]
