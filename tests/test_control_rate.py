"""The FC's control rate (FC_CTRL_RATE) on the simulation clock: the law runs on the first state at
or after each tick of its clock and the last command is held in between (fc.control.control_due),
in the FC's processes and in the in-process runner alike."""
import numpy as np
import pytest

from fc.control import C_LAST, clock, control_due


def _schedule(rate, sample_us, n):
    C = clock(rate)
    steps = []
    for k in range(n):
        due, h = control_due(C, k * sample_us, sample_us * 1e-6)
        if due:
            steps.append((k * sample_us, h))
    return steps


@pytest.mark.parametrize("rate,sample_us", [(1000, 1000), (400, 1000), (250, 1000), (333, 1000),
                                            (100, 4000), (1000, 4000), (50, 1000)])
def test_the_law_runs_at_the_clocks_mean_rate_or_at_every_slower_sample(rate, sample_us):
    steps = _schedule(rate, sample_us, 10 * 1_000_000 // sample_us)     # 10 s
    per_s = len(steps) / 10.0
    assert per_s == pytest.approx(min(rate, 1e6 / sample_us), abs=0.2)
    t = np.array([s[0] for s in steps])
    gaps = np.diff(t)
    # each step on a sample, none farther from the last than one period plus one sample
    assert gaps.min() >= sample_us and gaps.max() <= max(1e6 / rate, sample_us) + sample_us
    # the law is given the time since its own last run (the first: the sample interval)
    assert steps[0][1] == sample_us * 1e-6
    assert np.allclose([h for _, h in steps[1:]], gaps * 1e-6, rtol=0, atol=1e-15)


def test_at_the_sample_rate_every_sample_is_a_step_with_the_samples_own_step_bit_for_bit():
    """The default (1000 Hz on 1 kHz states): what the FC did before the clock, bit for bit."""
    C = clock(1000.0)
    last = None
    for tu in range(0, 5_000_000, 1000):
        due, h = control_due(C, tu, 0.001)
        assert due and h == ((tu - last) * 1e-6 if last is not None else 0.001)
        last = tu
    assert C[C_LAST] == last


def test_a_slightly_early_sample_is_on_time_and_the_clock_does_not_drift():
    """States 1 kHz with +-50 us of jitter at 1000 Hz: every one a step; at 500 Hz every second."""
    rng = np.random.default_rng(1)
    t = np.arange(0, 2_000_000, 1000) + rng.integers(-50, 51, 2000)
    t[0] = 0
    for rate, want in ((1000.0, 2000), (500.0, 1000)):
        C = clock(rate)
        assert sum(control_due(C, int(x), 0.001)[0] for x in t) == want


@pytest.mark.process
def test_three_processes_at_250_hz_are_the_in_process_flight_bit_for_bit(tmp_path):
    """PD and ISMC at FC_CTRL_RATE 250 on the paper's vehicle over MAVLink (1 kHz states, every
    fourth a control step, the thrust and torques held in between) equal the in-process run."""
    from e2e_helpers import assert_same_truth, fly
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from sitl.truthlog import load as load_truth
    duration = 4.0
    out, res, _ = fly(tmp_path, "paper_circle", ["PD", "ISMC"], duration, (1.0, 3.0),
                      params={"FC_CTRL_RATE": 250.0})
    exp = load(str(out.parent / "exp.yaml"))
    assert res["parameters"]["FC_CTRL_RATE"] == 250.0
    for ctrl in ("PD", "ISMC"):
        r = simulate(exp.sitl, exp.params_for(ctrl), exp.items(duration), duration, seed=res["seed"])
        d = load_truth(str(out / f"{ctrl}.truth.npy"))
        d = d[d["t_flight"] >= 0]
        n = assert_same_truth(d, r["truth"], duration * 1000, ctrl)
        # the torques change only on the control clock's ticks: every fourth state
        changed = np.flatnonzero(np.diff(d["tau_phi"][:n]) != 0) + 1
        assert len(changed) > 100 and np.all(changed % 4 == 0), (ctrl, changed[:10])
        assert res["controllers"][ctrl]["energy"] == pytest.approx(r["energy"], rel=1e-6)


@pytest.mark.process
def test_the_iris_at_400_hz_holds_its_motor_outputs_between_ticks_as_in_process(tmp_path):
    """The rotor-level vehicle at FC_CTRL_RATE 400 on 1 kHz states: the motor outputs change on
    the clock's ticks only (2.5 ms apart on average: 2 or 3 states), as the in-process run's."""
    from e2e_helpers import assert_same_truth, fly
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from sitl.truthlog import load as load_truth
    duration = 3.0
    out, res, _ = fly(tmp_path, "paper_circle", ["PD"], duration, (1.0, 2.0), sitl="sitl_iris.yaml",
                      params={"FC_CTRL_RATE": 400.0})
    exp = load(str(out.parent / "exp.yaml"))
    r = simulate(exp.sitl, exp.params_for("PD"), exp.items(duration), duration, seed=res["seed"])
    d = load_truth(str(out / "PD.truth.npy"))
    d = d[d["t_flight"] >= 0]
    n = assert_same_truth(d, r["truth"], duration * 1000)
    ticks = {tu // 1000 for tu, _ in _schedule(400, 1000, n)}
    for i in range(1, 5):
        changed = set(np.flatnonzero(np.diff(d[f"cmd_{i}"][:n]) != 0) + 1)
        assert changed <= ticks and len(changed) > 0.5 * len(ticks), i
