"""A rotor-level vehicle's description (sitl/rotors.py steps it): mass, full inertia, rotors at
their positions with their spin, the motor model, faults; read from configs/vehicles/*.yaml and
checked, so that a vehicle that makes no physical sense (a negative time constant, fewer than
three rotors, less thrust at full speed than weight, an inertia no rigid body has) is refused
with the key that says so, before anything starts."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .rotors import (MAX_ROTORS, R_G, R_J, R_JI, R_KQ, R_KT, R_LEN, R_MASS, R_N, R_ROT, R_TDN, R_TUP,
                     R_WIDLE, R_WMAX, ROT_EFF, ROT_LEN, ROT_SPIN, ROT_TFAULT, ROT_X, ROT_Y)

FRAMES = ("quad_x", "quad_plus", "hex_x")


class VehicleError(ValueError):
    """A vehicle description that makes no physical sense, with the key that says so."""


@dataclass(frozen=True)
class Rotor:
    x: float            # m, forward of the centre of mass
    y: float            # m, to the left
    spin: int           # +1 counter-clockwise seen from above, -1 clockwise


@dataclass(frozen=True)
class Fault:
    rotor: int          # 1-based, in the airframe's motor order
    at: float           # s of flight time (since arming)
    efficiency: float   # 0: the rotor fails; 0.5: half its thrust and drag


def frame_rotors(frame: str, arm: float) -> tuple:
    """The rotors of a standard frame in PX4's motor order (its airframe reference):
    quad_x: 1 front right CCW, 2 rear left CCW, 3 front left CW, 4 rear right CW;
    quad_plus: 1 right CCW, 2 left CCW, 3 front CW, 4 rear CW;
    hex_x: 1 right CW, 2 left CCW, 3 front left CW, 4 rear right CCW, 5 front right CCW,
    6 rear left CW (arms at 30 degrees off the lateral axis)."""
    if frame == "quad_x":
        a = arm / math.sqrt(2.0)
        return (Rotor(a, -a, 1), Rotor(-a, a, 1), Rotor(a, a, -1), Rotor(-a, -a, -1))
    if frame == "quad_plus":
        return (Rotor(0.0, -arm, 1), Rotor(0.0, arm, 1), Rotor(arm, 0.0, -1), Rotor(-arm, 0.0, -1))
    if frame == "hex_x":
        out = []
        for deg, spin in ((-90, -1), (90, 1), (30, -1), (-150, 1), (-30, 1), (150, -1)):
            t = math.radians(deg)
            out.append(Rotor(arm * math.cos(t), arm * math.sin(t), spin))
        return tuple(out)
    raise VehicleError(f"vehicle.frame: {frame!r} is not one of {', '.join(FRAMES)} "
                       "(or give rotors: [[x, y, spin], ...])")


def _num(d: dict, key: str, where: str, positive=True, minimum=None) -> float:
    if key not in d:
        raise VehicleError(f"{where}.{key}: missing")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise VehicleError(f"{where}.{key}: {v!r} is not a number")
    v = float(v)
    if not math.isfinite(v):
        raise VehicleError(f"{where}.{key}: {v} is not finite")
    if positive and not v > 0:
        raise VehicleError(f"{where}.{key}: must be > 0, got {v:g}")
    if minimum is not None and v < minimum:
        raise VehicleError(f"{where}.{key}: must be >= {minimum:g}, got {v:g}")
    return v


@dataclass(frozen=True)
class RotorVehicle:
    """A rotor-level vehicle; from_dict reads configs/vehicles/*.yaml's `vehicle:` section."""
    mass: float
    inertia: tuple              # 3x3, row-major, kg m^2 (body FLU)
    rotors: tuple               # Rotor, in the airframe's motor order
    k_t: float                  # N / (rad/s)^2
    k_q: float                  # N m / (rad/s)^2
    tau_up: float               # s
    tau_down: float             # s
    w_idle: float               # rad/s, the speed of a zero command while armed
    w_max: float                # rad/s, the speed of a full command
    g: float = 9.81
    faults: tuple = field(default=())
    name: str = ""
    source: str = ""

    KEYS = ("model", "name", "source", "mass", "inertia", "g", "frame", "arm", "rotors",
            "motor_constant", "moment_constant", "time_constant_up", "time_constant_down",
            "idle_speed", "max_speed", "faults", "coriolis")

    @classmethod
    def from_dict(cls, d: dict, where: str = "vehicle") -> "RotorVehicle":
        if not isinstance(d, dict):
            raise VehicleError(f"{where}: must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - set(cls.KEYS))
        if unknown:
            raise VehicleError(f"{where}: unknown key(s) {unknown}; known: {', '.join(cls.KEYS)}")
        mass = _num(d, "mass", where)
        g = _num(d, "g", where) if "g" in d else 9.81
        J = d.get("inertia")
        if isinstance(J, (list, tuple)) and len(J) == 3 and all(not isinstance(x, (list, tuple)) for x in J):
            J = [[J[0], 0.0, 0.0], [0.0, J[1], 0.0], [0.0, 0.0, J[2]]]
        try:
            Jm = np.array(J, dtype=float)
        except (TypeError, ValueError):
            raise VehicleError(f"{where}.inertia: [Jxx, Jyy, Jzz] or a 3x3 matrix, got {J!r}") from None
        if Jm.shape != (3, 3) or not np.all(np.isfinite(Jm)):
            raise VehicleError(f"{where}.inertia: [Jxx, Jyy, Jzz] or a 3x3 matrix of numbers, got {J!r}")
        if not np.allclose(Jm, Jm.T, rtol=0, atol=1e-12 * max(1.0, np.abs(Jm).max())):
            raise VehicleError(f"{where}.inertia: not symmetric")
        ev = np.linalg.eigvalsh(Jm)
        if not ev.min() > 0:
            raise VehicleError(f"{where}.inertia: not positive definite (eigenvalues {ev.round(6).tolist()})")
        p1, p2, p3 = sorted(ev)
        if p3 > p1 + p2 + 1e-12 * p3:
            raise VehicleError(f"{where}.inertia: principal moments {p1:g}, {p2:g}, {p3:g} break the "
                               "triangle inequality (no rigid body has them)")
        if "rotors" in d and "frame" in d:
            raise VehicleError(f"{where}: give frame (with arm) or rotors, not both")
        if "rotors" in d:
            rs = d["rotors"]
            if not isinstance(rs, (list, tuple)):
                raise VehicleError(f"{where}.rotors: a list of [x, y, spin], got {rs!r}")
            rotors = []
            for i, r in enumerate(rs, 1):
                if not (isinstance(r, (list, tuple)) and len(r) == 3):
                    raise VehicleError(f"{where}.rotors[{i}]: [x, y, spin], got {r!r}")
                x, y, s = r
                if isinstance(s, str):
                    s = {"ccw": 1, "cw": -1}.get(s.lower(), s)
                if s not in (1, -1) or isinstance(s, bool):
                    raise VehicleError(f"{where}.rotors[{i}]: spin must be 1 (ccw) or -1 (cw), got {r[2]!r}")
                xy = _num({"x": x, "y": y}, "x", f"{where}.rotors[{i}]", positive=False), \
                    _num({"x": x, "y": y}, "y", f"{where}.rotors[{i}]", positive=False)
                rotors.append(Rotor(xy[0], xy[1], int(s)))
            rotors = tuple(rotors)
        elif "frame" in d:
            rotors = frame_rotors(d["frame"], _num(d, "arm", where))
        else:
            raise VehicleError(f"{where}: needs frame (quad_x, quad_plus, hex_x) with arm, or rotors")
        n = len(rotors)
        if n < 3:
            raise VehicleError(f"{where}: {n} rotor(s); a multirotor needs at least 3 to control its attitude")
        if n > MAX_ROTORS:
            raise VehicleError(f"{where}: {n} rotors; at most {MAX_ROTORS} are modelled")
        k_t = _num(d, "motor_constant", where)
        k_q = _num(d, "moment_constant", where) * k_t
        tau_up = _num(d, "time_constant_up", where)
        tau_down = _num(d, "time_constant_down", where)
        w_idle = _num(d, "idle_speed", where, positive=False, minimum=0.0) if "idle_speed" in d else 0.0
        w_max = _num(d, "max_speed", where)
        if not w_max > w_idle:
            raise VehicleError(f"{where}.max_speed: {w_max:g} rad/s must exceed idle_speed {w_idle:g}")
        faults = []
        for i, f in enumerate(d.get("faults") or [], 1):
            w = f"{where}.faults[{i}]"
            if not isinstance(f, dict) or set(f) - {"rotor", "at", "efficiency"}:
                raise VehicleError(f"{w}: {{rotor: N, at: SECONDS, efficiency: 0..1}}, got {f!r}")
            r = f.get("rotor")
            if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= n:
                raise VehicleError(f"{w}.rotor: a motor number 1..{n}, got {r!r}")
            at = _num(f, "at", w, positive=False, minimum=0.0)
            eff = _num(f, "efficiency", w, positive=False, minimum=0.0)
            if eff > 1.0:
                raise VehicleError(f"{w}.efficiency: at most 1, got {eff:g}")
            faults.append(Fault(r, at, eff))
        v = cls(mass=mass, inertia=tuple(float(x) for x in Jm.ravel()), rotors=rotors, k_t=k_t, k_q=k_q,
                tau_up=tau_up, tau_down=tau_down, w_idle=w_idle, w_max=w_max, g=g, faults=tuple(faults),
                name=str(d.get("name", "")), source=str(d.get("source", "")))
        B = v.effectiveness()
        if np.linalg.matrix_rank(B, tol=1e-9 * np.abs(B).max()) < 4:
            raise VehicleError(f"{where}: the rotors cannot produce thrust, roll, pitch and yaw "
                               "independently (their effectiveness matrix has rank < 4)")
        weight = mass * g
        if v.max_thrust <= weight:
            raise VehicleError(f"{where}: the thrust at full speed, {v.max_thrust:.3g} N "
                               f"({n} x motor_constant x max_speed^2), is not above the weight, "
                               f"{weight:.3g} N: it cannot take off")
        return v

    def as_dict(self) -> dict:
        """The description as JSON (what a run is named by, what results.json records)."""
        return {"model": "rotors", "name": self.name, "source": self.source, "mass": self.mass,
                "inertia": list(self.inertia), "g": self.g,
                "rotors": [[r.x, r.y, r.spin] for r in self.rotors], "k_t": self.k_t, "k_q": self.k_q,
                "time_constant_up": self.tau_up, "time_constant_down": self.tau_down,
                "idle_speed": self.w_idle, "max_speed": self.w_max,
                "faults": [[f.rotor, f.at, f.efficiency] for f in self.faults]}

    @property
    def n(self) -> int:
        return len(self.rotors)

    @property
    def max_thrust(self) -> float:
        return self.n * self.k_t * self.w_max ** 2

    def inertia_matrix(self) -> np.ndarray:
        return np.array(self.inertia, dtype=float).reshape(3, 3)

    def effectiveness(self) -> np.ndarray:
        """B (4 x N): (thrust, tau_x, tau_y, tau_z) per newton of each rotor's thrust."""
        ratio = self.k_q / self.k_t
        return np.array([[1.0] * self.n,
                         [r.y for r in self.rotors],
                         [-r.x for r in self.rotors],
                         [-r.spin * ratio for r in self.rotors]], dtype=float)

    def hover_speed(self) -> float:
        """The rotor speed at which equal rotors hold the weight, rad/s."""
        return math.sqrt(self.mass * self.g / (self.n * self.k_t))

    def hover_command(self) -> float:
        """The normalised command of hover (what PX4 calls the hover thrust, in command units)."""
        return (self.hover_speed() - self.w_idle) / (self.w_max - self.w_idle)

    def params(self) -> np.ndarray:
        """The flat array the kernels read (R_* layout)."""
        P = np.zeros(R_LEN)
        J = self.inertia_matrix()
        P[R_MASS], P[R_G] = self.mass, self.g
        P[R_J:R_J + 9] = J.ravel()
        P[R_JI:R_JI + 9] = np.linalg.inv(J).ravel()
        P[R_KT], P[R_KQ], P[R_TUP], P[R_TDN] = self.k_t, self.k_q, self.tau_up, self.tau_down
        P[R_WIDLE], P[R_WMAX], P[R_N] = self.w_idle, self.w_max, self.n
        for i, r in enumerate(self.rotors):
            b = R_ROT + ROT_LEN * i
            P[b + ROT_X], P[b + ROT_Y], P[b + ROT_SPIN] = r.x, r.y, r.spin
            P[b + ROT_EFF], P[b + ROT_TFAULT] = 1.0, math.inf
        for f in self.faults:
            b = R_ROT + ROT_LEN * (f.rotor - 1)
            if f.at < P[b + ROT_TFAULT]:
                P[b + ROT_EFF], P[b + ROT_TFAULT] = f.efficiency, f.at
        return P
