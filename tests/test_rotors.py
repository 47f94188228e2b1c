"""The rotor-level vehicle (sitl/rotors.py) and the FC's control allocation (fc/allocation.py):
known answers (hover, the lag's time constants, conservation laws), the round trips between the
two, PX4's saturation priorities, and every description that makes no physical sense refused."""
import math
import os

import numpy as np
import pytest
import yaml

from fc import allocation as al
from sitl import rotors as ro
from sitl.rotor_vehicle import FRAMES, RotorVehicle, VehicleError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def iris(**change):
    with open(os.path.join(ROOT, "configs", "vehicles", "iris.yaml")) as f:
        d = yaml.safe_load(f)["vehicle"]
    d.update(change)
    return RotorVehicle.from_dict(d)


def alloc_for(v):
    return al.allocation_params(v.effectiveness(), v.k_t, v.w_idle, v.w_max, v.inertia_matrix())


def allocate(A, vec):
    n = int(A[al.A_N])
    f, work, out = np.zeros(n), np.zeros(n), np.zeros(n)
    clipped = al.allocate(A, tuple(float(x) for x in vec), f, work, out)
    return f, out, clipped


AIR = (0.0, 0.0, 5.0) + (0.0,) * 9        # hovering at 5 m, at rest


def test_iris_hovers_on_its_hover_command():
    v = iris()
    assert v.n == 4 and v.max_thrust == pytest.approx(4 * 5.84e-6 * 1100 ** 2)
    R = v.params()
    W = np.full(4, v.hover_speed())
    cmd = np.full(4, v.hover_command())
    f = ro.rotor_forces(R, W, cmd, True, 1.0, 0.001)
    assert f[0] == pytest.approx(v.mass * v.g, rel=1e-12)
    assert max(abs(x) for x in f[1:]) < 1e-12
    assert np.allclose(W, v.hover_speed(), rtol=1e-12)
    s, landed, _ = ro.rotor_airframe_step(R, W, AIR, False, cmd, True, 1.0, (0.0, 0.0, 0.0), 0.001)
    assert not landed and max(abs(a - b) for a, b in zip(s, AIR)) < 1e-12


def test_the_motor_lag_has_its_two_time_constants_and_the_exact_mean_of_w_squared():
    v = iris()
    h = 1e-4
    w = 0.0
    for _ in range(round(v.tau_up / h)):
        w, _ = ro.motor_step(w, 1000.0, v.tau_up, v.tau_down, h)
    assert w == pytest.approx(1000.0 * (1 - math.exp(-1)), rel=1e-9)      # 63.2 % after tau_up
    for _ in range(round(v.tau_down / h)):
        w1, _ = ro.motor_step(w, 0.0, v.tau_up, v.tau_down, h)
        w = w1
    assert w == pytest.approx(1000.0 * (1 - math.exp(-1)) * math.exp(-1), rel=1e-9)
    # the mean of w^2 over one step against a fine quadrature of the same lag
    w0, ref, hh = 300.0, 900.0, 0.004
    _, m2 = ro.motor_step(w0, ref, v.tau_up, v.tau_down, hh)
    t = np.linspace(0, hh, 200001)
    ws = ref + (w0 - ref) * np.exp(-t / v.tau_up)
    assert m2 == pytest.approx(np.trapezoid(ws ** 2, t) / hh, rel=1e-9)


def test_commands_to_speeds_as_px4s_gazebo_iris_maps_them():
    R = iris().params()
    assert ro.speed_reference(R, 0.0, True) == 100.0 and ro.speed_reference(R, 1.0, True) == 1100.0
    assert ro.speed_reference(R, 0.5, True) == 600.0 and ro.speed_reference(R, 0.5, False) == 0.0
    assert ro.speed_reference(R, 7.0, True) == 1100.0 and ro.speed_reference(R, float("nan"), True) == 100.0


def test_a_failed_rotor_takes_its_thrust_and_its_drag_from_its_time_on():
    v = iris(faults=[{"rotor": 3, "at": 10.0, "efficiency": 0.0}])
    R = v.params()
    W = np.full(4, v.hover_speed())
    cmd = np.full(4, v.hover_command())
    before = ro.rotor_forces(R, W.copy(), cmd, True, 9.999, 0.001)
    after = ro.rotor_forces(R, W.copy(), cmd, True, 10.0, 0.001)
    assert before[0] == pytest.approx(v.mass * v.g)
    assert after[0] == pytest.approx(0.75 * v.mass * v.g)
    f3 = v.mass * v.g / 4                                    # rotor 3: front left, CW
    assert after[1] == pytest.approx(-0.22 * f3) and after[2] == pytest.approx(0.13 * f3)
    assert after[3] == pytest.approx(-0.06 * f3)             # its CW drag gone: the CCW pair's remains


def test_the_rigid_body_keeps_its_angular_momentum_without_torque():
    """An asymmetric body with products of inertia, tumbling: |J w| and the energy stay put."""
    v = iris(inertia=[[0.03, 0.002, -0.001], [0.002, 0.05, 0.003], [-0.001, 0.003, 0.07]])
    R = v.params()
    J = v.inertia_matrix()
    s = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.1, -0.2, 0.3, 1.0, -0.5, 0.8)

    def rates(s):
        phi, th, dphi, dth, dpsi = s[6], s[7], s[9], s[10], s[11]
        return np.array([dphi - math.sin(th) * dpsi,
                         math.cos(phi) * dth + math.sin(phi) * math.cos(th) * dpsi,
                         -math.sin(phi) * dth + math.cos(phi) * math.cos(th) * dpsi])
    w0 = rates(s)
    L0, E0 = np.linalg.norm(J @ w0), w0 @ J @ w0
    for _ in range(500):
        s = ro.body_rk4(R, s, (v.mass * v.g, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.001)
    w1 = rates(s)
    assert np.linalg.norm(J @ w1) == pytest.approx(L0, rel=1e-9)
    assert w1 @ J @ w1 == pytest.approx(E0, rel=1e-9)


def test_the_fcs_body_torque_gives_the_euler_accelerations_the_law_asked_for():
    rng = np.random.default_rng(3)
    v = iris(inertia=[[0.03, 0.002, -0.001], [0.002, 0.05, 0.003], [-0.001, 0.003, 0.07]])
    R, A = v.params(), alloc_for(v)
    for _ in range(50):
        eta = tuple(rng.uniform(-0.6, 0.6, 3)) + tuple(rng.uniform(-2, 2, 3))
        acc = tuple(rng.uniform(-5, 5, 3))
        tau = al.body_torque(eta, acc, A)
        s = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0) + eta
        ds = ro.body_derivative(R, s, (10.0,) + tau, (0.0, 0.0, 0.0))
        assert np.allclose(ds[9:], acc, atol=1e-10)


def test_allocation_round_trip_and_hover():
    v = iris()
    A, B = alloc_for(v), v.effectiveness()
    f, u, clipped = allocate(A, (v.mass * v.g, 0.0, 0.0, 0.0))
    assert clipped == 0 and np.allclose(u, v.hover_command(), rtol=1e-12)
    for vec in ((14.0, 0.3, -0.2, 0.05), (18.0, -0.5, 0.4, -0.1), (10.0, 0.0, 0.0, 0.2)):
        f, u, clipped = allocate(A, vec)
        assert clipped == 0 and np.allclose(B @ f, vec, atol=1e-12), (vec, B @ f)
        # the commands drive the rotors to exactly these thrusts
        R = v.params()
        W = np.array([ro.speed_reference(R, x, True) for x in u])
        assert np.allclose(v.k_t * W ** 2, f, rtol=1e-12)


def test_saturation_keeps_roll_and_pitch_then_yaw_then_thrust():
    v = iris()
    A, B = alloc_for(v), v.effectiveness()
    hover = v.mass * v.g
    # a yaw demand far beyond what drag torque can give: roll, pitch and thrust kept, yaw reduced
    f, u, _ = allocate(A, (hover, 0.2, -0.1, 5.0))
    got = B @ f
    assert got[0] == pytest.approx(hover) and got[1] == pytest.approx(0.2) and got[2] == pytest.approx(-0.1)
    assert 0 < got[3] < 5.0
    # near full thrust with a roll demand: the thrust is lowered, the roll kept
    f, u, _ = allocate(A, (27.0, 1.0, 0.0, 0.0))
    got = B @ f
    assert got[1] == pytest.approx(1.0) and got[0] < 27.0 and max(u) == pytest.approx(1.0)
    # a roll demand no rotor pair can give: scaled down, the thrust not raised
    f, u, _ = allocate(A, (hover, 50.0, 0.0, 0.0))
    got = B @ f
    assert 0 < got[1] < 50.0 and got[0] <= hover + 1e-9 and abs(got[2]) < 1e-9
    # nothing asked but a command: every output within 0..1, nothing NaN
    for vec in ((0.0, 0.0, 0.0, 0.0), (-5.0, 0.0, 0.0, 0.0), (1e9, 1e9, -1e9, 1e9)):
        f, u, _ = allocate(A, vec)
        assert np.all((u >= 0) & (u <= 1)), (vec, u)


@pytest.mark.parametrize("frame", FRAMES)
def test_standard_frames_hover_without_torque(frame):
    v = RotorVehicle.from_dict(
        dict(mass=1.5, inertia=[0.03, 0.03, 0.05], frame=frame, arm=0.25, motor_constant=5.84e-6,
             moment_constant=0.06, time_constant_up=0.0125, time_constant_down=0.025,
             idle_speed=100.0, max_speed=1100.0))
    B = v.effectiveness()
    assert np.linalg.matrix_rank(B) == 4
    f, u, clipped = allocate(alloc_for(v), (v.mass * v.g, 0.0, 0.0, 0.0))
    assert clipped == 0 and np.allclose(B @ f, (v.mass * v.g, 0, 0, 0), atol=1e-12)


@pytest.mark.parametrize("change, says", [
    ({"time_constant_up": -0.01}, "time_constant_up: must be > 0"),
    ({"time_constant_down": 0}, "time_constant_down: must be > 0"),
    ({"rotors": [[0.2, 0.0, "ccw"], [-0.2, 0.0, "cw"]]}, "at least 3"),
    ({"mass": 3.0}, "not above the weight"),
    ({"max_speed": 50.0}, "must exceed idle_speed"),
    ({"motor_constant": "strong"}, "is not a number"),
    ({"mass": float("nan")}, "not finite"),
    ({"inertia": [0.03, -0.03, 0.05]}, "not positive definite"),
    ({"inertia": [0.01, 0.01, 0.05]}, "triangle inequality"),
    ({"rotors": [[0.1, 0.1, "up"], [0.1, -0.1, "cw"], [-0.1, 0.1, "cw"], [-0.1, -0.1, "ccw"]]}, "spin"),
    ({"rotors": [[0.1, 0.0, "ccw"], [0.2, 0.0, "cw"], [0.3, 0.0, "ccw"], [0.4, 0.0, "cw"]]}, "rank < 4"),
    ({"faults": [{"rotor": 5, "at": 1.0, "efficiency": 0.0}]}, "faults[1].rotor"),
    ({"faults": [{"rotor": 1, "at": 1.0, "efficiency": 1.5}]}, "at most 1"),
    ({"frame": "quad_x"}, "frame (with arm) or rotors, not both"),
    ({"wings": 2}, "unknown key"),
])
def test_a_vehicle_that_makes_no_physical_sense_is_refused_with_its_key(change, says):
    with pytest.raises(VehicleError) as e:
        iris(**change)
    assert says in str(e.value), str(e.value)


@pytest.mark.parametrize("experiment, controller", [
    ("paper_circle", "PD"), ("paper_circle", "DSMC"), ("paper_circle", "ISMC"),
    ("paper_rose", "ASMC"), ("paper_rose", "HINF")])
def test_every_law_flies_the_iris_through_the_allocation_with_the_papers_gains(experiment, controller):
    """Realistic motors, exact state, no wind: each law takes off from the paper's offset and
    follows its mission on the Iris with the normalised gains of Table 2 (q = 1 / J of the
    FC's model), the commands within 0..1. The ISMC's switching shows as chattering: its
    commands vary by far more per second than the PD's, and its yaw saturates the rotors."""
    from rotor_loop import fly
    r = fly(ROOT, experiment, controller, 12.0)
    assert r["finite"], r
    assert r["err"][-2000:].max() < 0.3, r["err"][-2000:].max()      # on the path by 10 s
    assert np.all(r["speeds"] <= 1100.0 + 1e-9) and np.all(r["speeds"] >= 100.0 - 1e-9)
    if controller == "PD":
        assert r["tv_per_s"] < 5 and r["saturated"] < 0.05
    if controller == "ISMC":
        assert r["tv_per_s"] > 100 and r["saturated"] > 0.1, (r["tv_per_s"], r["saturated"])


# ---------------------------------------------------------------- in the simulator and in process
def _iris_cfg(**wind):
    from sitl.config import load
    import dataclasses
    cfg = load(os.path.join(ROOT, "configs", "sitl_iris.yaml"))
    return dataclasses.replace(cfg, wind=dataclasses.replace(cfg.wind, **wind)) if wind else cfg


@pytest.mark.parametrize("experiment, controller", [
    ("paper_circle", "PD"), ("paper_circle", "ISMC"), ("paper_rose", "ASMC"), ("paper_rose", "HINF"),
    ("paper_circle", "DSMC")])
def test_the_in_process_runner_flies_the_iris_in_gusts(experiment, controller):
    """configs/sitl_iris.yaml through gcs.runs.inprocess.simulate, the gusts moved into the run:
    the same laws, the allocation, the float32 motor commands, the rotors; scored as any run.
    Beside the paper's vehicle flown the same way: the motors' lag costs each law little on
    this mission (its error within a quarter of the ideal vehicle's), and the ISMC's switching
    shows as chattering of the motor commands (its rotors saturated a good part of the time)."""
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from sitl.config import load as load_sitl
    import dataclasses
    exp = load(os.path.join(ROOT, "configs", "experiments", f"{experiment}.yaml"))
    errs = {}
    for name in ("sitl.yaml", "sitl_iris.yaml"):
        cfg = load_sitl(os.path.join(ROOT, "configs", name))
        cfg = dataclasses.replace(cfg, wind=dataclasses.replace(cfg.wind, window=(6.0, 12.0)))
        r = simulate(cfg, exp.params_for(controller), exp.items(12.0), 12.0, seed=3)
        d = r["truth"]
        assert np.all(np.isfinite(d["px"])) and np.any(d["delta_x"] != 0)
        e = np.hypot(d["px"] - r["reference"][:, 0], d["py"] - r["reference"][:, 1])
        errs[name] = e[d["t_flight"] > 4.0].max()
    assert errs["sitl_iris.yaml"] < 1.25 * errs["sitl.yaml"] + 0.05, errs
    rot = r["rotors"]
    assert all(100.0 <= w <= 1100.0 for w in rot["final_speeds"])
    assert np.all(d["u_z"][d["t_flight"] > 1.0] > 0)          # the rotors' mean thrust is what is logged
    if controller == "ISMC":
        assert rot["command_variation_per_s"] > 100 and rot["saturated_fraction"] > 0.1, rot
    if controller == "PD":
        assert rot["command_variation_per_s"] < 10 and rot["saturated_fraction"] < 0.01, rot


def test_the_in_process_runner_refuses_an_airframe_that_is_not_the_vehicles():
    """The FC's airframe parameters (fc/airframe.py) must describe the simulator's vehicle: the
    paper's parameters on the Iris, or a rotor-level airframe on the paper's vehicle, are
    refused before anything flies, naming both."""
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from sitl.config import load as load_sitl
    exp = load(os.path.join(ROOT, "configs", "experiments", "iris_circle.yaml"))
    paper = load_sitl(os.path.join(ROOT, "configs", "sitl.yaml"))
    with pytest.raises(ValueError, match="CA_ROTOR_COUNT 4, the simulator's vehicle 0 rotors"):
        simulate(paper, exp.params_for("PD"), exp.items(1.0), 1.0)
    with pytest.raises(ValueError, match="CA_ROTOR_COUNT 0, the simulator's vehicle 4 rotors"):
        simulate(exp.sitl, dict(exp.params_for("PD"), CA_ROTOR_COUNT=0), exp.items(1.0), 1.0)
    with pytest.raises(ValueError, match="would refuse to arm: airframe: the rotors' thrust at full speed"):
        simulate(exp.sitl, dict(exp.params_for("PD"), MOT_W_MAX=500.0), exp.items(1.0), 1.0)


@pytest.mark.parametrize("vehicle, says", [
    ({"preset": "nope"}, "no vehicle 'nope'"), ({"preset": "../iris"}, "a name of configs/vehicles/"),
    ({"preset": "iris", "time_constant_up": -1}, "time_constant_up: must be > 0"),
    ({"preset": "iris", "mass": 5.0}, "not above the weight"), ({"model": "jet"}, "'jet'")])
def test_bad_vehicles_in_a_sitl_config_are_config_errors(vehicle, says):
    from sitl.config import ConfigError, from_dict
    with pytest.raises(ConfigError) as e:
        from_dict({"vehicle": vehicle})
    assert says in str(e.value), str(e.value)


def test_a_campaign_run_on_the_iris_records_how_its_motors_were_driven():
    from gcs.config.experiment import load
    from gcs.runs.campaign import fly as fly_run
    exp = load(os.path.join(ROOT, "configs", "experiments", "iris_circle.yaml"))
    shared = {"sitl_cfg": exp.sitl, "params": exp.full_params(), "items": exp.items(5.0), "duration": 5.0}
    rows = {c: fly_run(shared, {"id": c, "point": "p", "controller": c, "seed": 1, "overrides": {}})
            for c in ("PD", "ISMC")}
    assert rows["ISMC"]["motor_command_variation_per_s"] > 100 > rows["PD"]["motor_command_variation_per_s"]
    assert 0 < rows["ISMC"]["rotor_saturated_fraction"] < 1


def test_a_campaign_on_the_iris_reports_how_its_motors_were_driven(tmp_path):
    """gcs campaign on a rotor-level vehicle (serial, in this process): campaign.md's table has
    each controller's rotor saturation and motor-command variation, with their units, beside the
    indices; the comparisons test them too."""
    import json
    from cli_inprocess import call
    from markdown_check import table_problems
    out = tmp_path / "c"
    p = call("gcs", "campaign", os.path.join(ROOT, "configs", "experiments", "iris_circle.yaml"), "--seeds", "1-2",
             "--duration", "5", "--serial", "--controllers", "PD,ISMC", "--out", str(out), timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    text = (out / "campaign.md").read_text()
    assert not table_problems(text)
    rows = [line for line in text.splitlines() if "motor_command_variation_per_s" in line and "| 1/s |" in line]
    assert [r.split("|")[1].strip() for r in rows] == ["PD", "ISMC"], rows
    an = json.loads((out / "campaign.json").read_text())
    assert {"rotor_saturated_fraction", "motor_command_variation_per_s"} <= {c["metric"] for c in an["comparisons"]}
    assert "rotor-level vehicle iris (4 rotors" in text and "motor outputs on the HIL link" in text
    assert an["vehicle"]["name"] == "iris"
