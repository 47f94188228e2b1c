"""The FC's airframe: what it knows of the vehicle it flies, as parameters, and the mixer.

CA_ROTOR_COUNT = 0 (the default) is the paper's vehicle: HIL_ACTUATOR_CONTROLS carries the total
thrust and the three torques, which the simulator applies exactly. N > 0 is a multirotor of N
rotors, described as PX4 describes it (its control allocation's CA_ROTORi_PX / PY / KM, body
FRD: x forward, y right, KM > 0 for a rotor spinning counter-clockwise seen from above), with the
motor model that turns a rotor's thrust into its normalised command (MOT_KT, MOT_W_IDLE,
MOT_W_MAX: thrust = MOT_KT w^2, w = MOT_W_IDLE + u (MOT_W_MAX - MOT_W_IDLE), as PX4's Gazebo
motor models have it) and the body's inertia (VEH_I*, FRD). Then HIL_ACTUATOR_CONTROLS carries
one output 0..1 per motor, in the airframe's motor order, as PX4 sends them.

`vehicle_params` writes these parameters for a vehicle description (what an airframe file is to
PX4: the ground station sets them); `Mixer` builds the allocation (fc/allocation.py) from the
parameters in force. The pre-arm check refuses an airframe whose rotors cannot give thrust,
roll, pitch and yaw independently, or whose motor model makes no sense.
"""
from __future__ import annotations

import numpy as np

from . import allocation
from .param_decl import INT32, REAL32, Param

MAX_ROTORS = allocation.MAX_ROTORS
INERTIA = ("IXX", "IYY", "IZZ", "IXY", "IXZ", "IYZ")
_IDX = {"IXX": (0, 0), "IYY": (1, 1), "IZZ": (2, 2), "IXY": (0, 1), "IXZ": (0, 2), "IYZ": (1, 2)}


def params() -> list:
    """The airframe's parameter declarations."""
    P = [Param("CA_ROTOR_COUNT", INT32, 0, 0, MAX_ROTORS, "",
               "rotors of the airframe (PX4's name): 0 the paper's vehicle (thrust and torques on "
               "the HIL link); 3..8 a multirotor (motor outputs 0..1 from the control allocation)")]
    for i in range(MAX_ROTORS):
        P.append(Param(f"CA_ROTOR{i}_PX", REAL32, 0.0, -10.0, 10.0, "m",
                       f"rotor {i}: position forward of the centre of mass (FRD x)"))
        P.append(Param(f"CA_ROTOR{i}_PY", REAL32, 0.0, -10.0, 10.0, "m",
                       f"rotor {i}: position right of the centre of mass (FRD y)"))
        P.append(Param(f"CA_ROTOR{i}_KM", REAL32, 0.05, -1.0, 1.0, "m",
                       f"rotor {i}: moment coefficient, drag torque / thrust; > 0 spinning "
                       "counter-clockwise seen from above, < 0 clockwise"))
    P.append(Param("MOT_KT", REAL32, 5.84e-6, 1e-9, 1.0, "N s^2",
                   "motor model: a rotor's thrust per rotor speed squared, N / (rad/s)^2"))
    P.append(Param("MOT_W_IDLE", REAL32, 100.0, 0.0, 1e5, "rad/s",
                   "motor model: the rotor speed of a zero output, armed"))
    P.append(Param("MOT_W_MAX", REAL32, 1100.0, 1.0, 1e5, "rad/s",
                   "motor model: the rotor speed of a full output"))
    P.append(Param("MOT_MODEL", INT32, 0, 0, 1, "",
                   "0: rotor speed linear in the output (MOT_W_IDLE..MOT_W_MAX), thrust MOT_KT w^2; 1: PX4's "
                   "thrust model, thrust / (MOT_KT MOT_W_MAX^2) = THR_MDL_FAC u^2 + (1 - THR_MDL_FAC) u"))
    P.append(Param("THR_MDL_FAC", REAL32, 0.0, 0.0, 1.0, "",
                   "PX4's thrust model factor (with MOT_MODEL 1): 0 thrust linear in the output, 1 quadratic"))
    for k, d in zip(INERTIA, (0.029125, 0.029125, 0.055225, 0.0, 0.0, 0.0)):
        lo = 1e-6 if k in ("IXX", "IYY", "IZZ") else -1e3
        P.append(Param(f"VEH_{k}", REAL32, d, lo, 1e3, "kg m^2",
                       f"the body's inertia {k[1:].lower()} (FRD) that the mixer's body torques use"))
    return P


AIRFRAME = frozenset(p.name for p in params() if p.name.startswith(("CA_", "MOT_", "VEH_I", "THR_MDL")))


def vehicle_params(v: dict) -> dict:
    """The airframe's parameters for a rotor-level vehicle description (sitl's RotorVehicle
    as_dict(): body FLU, spin +1 counter-clockwise), with its mass and gravity for the
    pre-control; {} for the paper's vehicle."""
    if v.get("model") != "rotors":
        return {}
    out = {"CA_ROTOR_COUNT": len(v["rotors"]), "VEH_MASS": v["mass"], "VEH_GRAV": v["g"],
           "MOT_KT": v["k_t"], "MOT_W_IDLE": v["idle_speed"], "MOT_W_MAX": v["max_speed"]}
    km = v["k_q"] / v["k_t"]
    for i, (x, y, spin) in enumerate(v["rotors"]):
        out[f"CA_ROTOR{i}_PX"], out[f"CA_ROTOR{i}_PY"], out[f"CA_ROTOR{i}_KM"] = x, -y, spin * km
    J = np.array(v["inertia"], dtype=float).reshape(3, 3)
    T = np.diag([1.0, -1.0, -1.0])            # FLU <-> FRD
    Jf = T @ J @ T
    for k, (a, b) in _IDX.items():
        out[f"VEH_{k}"] = float(Jf[a, b]) + 0.0
    return out


def geometry(p):
    """(effectiveness B (4 x N, body FLU: thrust, tau_x, tau_y, tau_z per newton of each rotor),
    inertia (3 x 3, FLU)) from the parameter values p (a mapping name -> value)."""
    n = int(p["CA_ROTOR_COUNT"])
    B = np.zeros((4, n))
    for i in range(n):
        x, y, km = p[f"CA_ROTOR{i}_PX"], -p[f"CA_ROTOR{i}_PY"], p[f"CA_ROTOR{i}_KM"]
        B[:, i] = (1.0, y, -x, -km)
    Jf = np.zeros((3, 3))
    for k, (a, b) in _IDX.items():
        Jf[a, b] = Jf[b, a] = p[f"VEH_{k}"]
    T = np.diag([1.0, -1.0, -1.0])
    return B, T @ Jf @ T


def problems(p) -> str | None:
    """Why the airframe in p cannot be flown (the pre-arm check's words), or None."""
    n = int(p["CA_ROTOR_COUNT"])
    if n == 0:
        return None
    if n < 3:
        return f"CA_ROTOR_COUNT {n}: a multirotor needs at least 3 rotors"
    if int(p["MOT_MODEL"]) == 0 and not p["MOT_W_MAX"] > p["MOT_W_IDLE"]:
        return f"MOT_W_MAX {p['MOT_W_MAX']:g} rad/s is not above MOT_W_IDLE {p['MOT_W_IDLE']:g}"
    B, J = geometry(p)
    if np.linalg.matrix_rank(B, tol=1e-9 * max(np.abs(B).max(), 1e-12)) < 4:
        return ("the rotors (CA_ROTOR*_PX, _PY, _KM) cannot give thrust, roll, pitch and yaw "
                "independently")
    ev = np.linalg.eigvalsh(J)
    if not ev.min() > 0:
        return "the inertia (VEH_I*) is not positive definite"
    weight = p["VEH_MASS"] * p["VEH_GRAV"]
    full = n * p["MOT_KT"] * p["MOT_W_MAX"] ** 2
    if full <= weight:
        return (f"the rotors' thrust at full speed, {full:.3g} N (CA_ROTOR_COUNT x MOT_KT x "
                f"MOT_W_MAX^2), is not above the weight, {weight:.3g} N")
    return None


def allocation_array(p) -> np.ndarray:
    """The allocation's constants (fc/allocation.py's A) for the parameter values p; A_N = 0
    (no allocation) for the paper's vehicle."""
    if int(p["CA_ROTOR_COUNT"]) == 0:
        return np.zeros(allocation.A_LEN)
    B, J = geometry(p)
    jq = (p["VEH_J_PHI"], p["VEH_J_THE"], p["VEH_J_PSI"])
    return allocation.allocation_params(B, p["MOT_KT"], p["MOT_W_IDLE"], p["MOT_W_MAX"], J, jq,
                                        p["THR_MDL_FAC"] if int(p["MOT_MODEL"]) == 1 else -1.0)


class Mixer:
    """The allocation in force: `motors(s, u, armed)` -> the motor outputs of one step. It
    follows the parameters (on_params); `n` is 0 for the paper's vehicle."""

    def __init__(self, store, armed=lambda: False):
        self.scratch = np.zeros(3 * MAX_ROTORS)
        self.armed = armed          # the commander's: the airframe does not change in flight
        self.values = None
        self.on_params(store)

    arrays = property(lambda self: (self.A, self.scratch, self.cmd))    # the fast path's (fc/node.py)

    def on_params(self, store):
        """The parameters in force; ValueError (the change refused) for another airframe while
        armed: a vehicle does not change its rotors in flight."""
        p = store.gains()
        values = tuple(v for k, v in p.items() if k in AIRFRAME)
        if values == self.values:
            self.A[allocation.A_JQ:allocation.A_JQ + 3] = (p["VEH_J_PHI"], p["VEH_J_THE"], p["VEH_J_PSI"])
            return
        if self.values is not None and self.armed():
            raise ValueError("the airframe (CA_*, MOT_*, VEH_I*) cannot change while armed")
        self.values = values
        self.n = int(p["CA_ROTOR_COUNT"])
        self.problem = problems(p)
        self.A = allocation_array(p) if self.problem is None else np.zeros(allocation.A_LEN)
        self.cmd = np.zeros(max(self.n, 1))

    def watch(self, armed):
        """Follow the commander's armed state (a callable); returns the pre-arm check."""
        self.armed = armed
        return self.check

    def check(self):
        """The pre-arm check (fc/commander.py's arm_checks): the airframe's problem or None."""
        return self.problem and f"airframe: {self.problem}"

    def motors(self, s, u, armed: bool) -> np.ndarray:
        """The normalised motor outputs for the law's u = (u_z, tau_phi, tau_theta, tau_psi) at
        state s: zero unless armed (the motors stop)."""
        if not armed or self.problem is not None:
            self.cmd[:] = 0.0
            return self.cmd[:self.n]
        allocation.mix(self.A, (s[6], s[7], s[8], s[9], s[10], s[11]), (u[0], u[1], u[2], u[3]),
                       self.scratch, self.cmd)
        return self.cmd[:self.n]
