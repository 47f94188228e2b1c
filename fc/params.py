"""The FC's parameter table: every parameter declared once, with its metadata.

Types: REAL32 values are stored rounded to float32, so that what is read back over MAVLink is
exactly what the controller uses. INT32 values travel bytewise in PARAM_VALUE.param_value (the
MAVLink default, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from .control import SUBSYSTEMS, Gains

REAL32 = 9   # MAV_PARAM_TYPE_REAL32
INT32 = 6    # MAV_PARAM_TYPE_INT32


@dataclass(frozen=True)
class Param:
    name: str
    type: int
    default: float
    min: float
    max: float
    unit: str
    desc: str


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


_LONG = {"z": "altitude", "phi": "roll", "theta": "pitch", "psi": "yaw"}
_PFX = {"z": "Z", "phi": "PHI", "theta": "THE", "psi": "PSI"}
_RHO = {"z": 30.0, "phi": 40.0, "theta": 40.0, "psi": 40.0}
_R = {"z": 2.0, "phi": 1.0, "theta": 1.0, "psi": 2.0}


def _declare():
    P = []
    P.append(Param("CTRL_TYPE", INT32, 0, 0, 4, "", "Controller: 0 PD, 1 DSMC, 2 ISMC, 3 ASMC, 4 HINF"))
    for s in SUBSYSTEMS:
        p, n = _PFX[s], _LONG[s]
        P.append(Param(f"{p}_K1", REAL32, 11.0762, 0.0, 1e4, "1/s^2",
                       f"{n}: proportional gain k1 of the normalised double integrator (Table 2)"))
        P.append(Param(f"{p}_K2", REAL32, 7.9104, 0.0, 1e4, "1/s",
                       f"{n}: derivative gain k2 of the normalised double integrator (Table 2)"))
    for ax, (k1, k2) in (("X", (2.0, 2.4)), ("Y", (2.0, 5.0))):
        P.append(Param(f"{ax}_K1", REAL32, k1, 0.0, 1e3, "1/s^2", f"outer loop {ax.lower()}: k1"))
        P.append(Param(f"{ax}_K2", REAL32, k2, 0.0, 1e3, "1/s", f"outer loop {ax.lower()}: k2"))
    for s in SUBSYSTEMS:
        p, n = _PFX[s], _LONG[s]
        P.append(Param(f"{p}_RHO", REAL32, _RHO[s], 0.0, 1e5, "",
                       f"{n}: DSMC switching gain rho (eq. 28, normalised units)"))
    for s in SUBSYSTEMS:
        p, n = _PFX[s], _LONG[s]
        P.append(Param(f"{p}_R", REAL32, _R[s], 0.0, 1e5, "", f"{n}: ISMC gain R (eq. 56)"))
        P.append(Param(f"{p}_G1", REAL32, 0.1, -1e3, 1e3, "", f"{n}: ISMC surface weight G[0] (eq. 55)"))
        P.append(Param(f"{p}_G2", REAL32, 0.1, -1e3, 1e3, "", f"{n}: ISMC surface weight G[1] (eq. 55)"))
    for s in SUBSYSTEMS:
        p, n = _PFX[s], _LONG[s]
        P.append(Param(f"{p}_AS_LAM", REAL32, 1.4002, 1e-3, 1e3, "1/s",
                       f"{n}: ASMC surface slope lambda, s = e' + lambda e (eq. 63)"))
        P.append(Param(f"{p}_AS_KS", REAL32, 7.9104, 0.0, 1e4, "1/s",
                       f"{n}: ASMC linear gain k_s, v1 = -k_s s (eq. 64, normalised)"))
        P.append(Param(f"{p}_AS_KAP1", REAL32, 20.0, 0.0, 1e5, "",
                       f"{n}: ASMC adaptation rate kappa1 (eq. 66)"))
        P.append(Param(f"{p}_AS_KAP2", REAL32, 1.0, 1e-6, 1e5, "",
                       f"{n}: ASMC adaptation scale kappa2 (eq. 66)"))
        P.append(Param(f"{p}_AS_EPS1", REAL32, 0.05, 1e-6, 1e3, "",
                       f"{n}: ASMC band eps1 on |s| (eq. 66); eps2 = eps1 / 10"))
    for s in ("phi", "theta", "psi"):
        p, n = _PFX[s], _LONG[s]
        P.append(Param(f"{p}_HI_A", REAL32, 9.49248, 0.0, 1e4, "N m s/rad",
                       f"{n}: H-infinity rate gain a, tau = b Y - a e' (eq. 67)"))
        P.append(Param(f"{p}_HI_B", REAL32, 6.64572, 0.0, 1e4, "N m",
                       f"{n}: H-infinity gain b on Y of eq. (68)"))
    P.append(Param("ISMC_FORM", INT32, 0, 0, 1, "",
                   "ISMC switching law: 0 literal eq. (56), 1 textbook -(G B)^-1 rho sign(s)"))
    P.append(Param("REF_BW", REAL32, 20.0, 0.5, 500.0, "rad/s",
                   "attitude command filter natural frequency (gives r, r', r'' of phi, theta)"))
    P.append(Param("REF_ZETA", REAL32, 1.0, 0.1, 5.0, "", "attitude command filter damping"))
    P.append(Param("TILT_MAX", REAL32, 80.0, 1.0, 89.0, "deg",
                   "limit of the commanded roll and pitch (Assumption 1)"))
    P.append(Param("VEH_MASS", REAL32, 1.6, 0.01, 1e3, "kg", "vehicle mass M used by the pre-control"))
    P.append(Param("VEH_J_PHI", REAL32, 1.2, 1e-4, 1e3, "kg m^2", "inertia J_phi"))
    P.append(Param("VEH_J_THE", REAL32, 1.2, 1e-4, 1e3, "kg m^2", "inertia J_theta"))
    P.append(Param("VEH_J_PSI", REAL32, 1.2, 1e-4, 1e3, "kg m^2", "inertia J_psi"))
    P.append(Param("VEH_GRAV", REAL32, 9.8, 1.0, 30.0, "m/s^2", "gravity g"))
    P.append(Param("THR_MAX", REAL32, 31.36, 0.1, 1e4, "N",
                   "thrust that ATTITUDE_TARGET.thrust = 1 stands for (display only)"))
    P.append(Param("TLM_RATE", REAL32, 50.0, 0.1, 1000.0, "Hz",
                   "telemetry rate in simulation time"))
    P.append(Param("MIS_SPEED", REAL32, 2.0, 0.1, 20.0, "m/s",
                   "cruise speed of plain waypoint missions, takeoff and return"))
    P.append(Param("LAND_SPEED", REAL32, 0.7, 0.1, 5.0, "m/s", "descent speed when landing"))
    P.append(Param("TKO_ALT", REAL32, 2.5, 0.2, 100.0, "m",
                   "takeoff altitude when MAV_CMD_NAV_TAKEOFF gives none"))
    P.append(Param("OFB_LOSS_T", REAL32, 1.0, 0.1, 60.0, "s",
                   "offboard setpoint loss timeout (simulation time): then HOLD"))
    P.append(Param("HOME_LAT", INT32, 473977420, -900000000, 900000000, "degE7",
                   "latitude of the local origin (home) for global frames"))
    P.append(Param("HOME_LON", INT32, 85455940, -1800000000, 1800000000, "degE7",
                   "longitude of the local origin (home)"))
    P.append(Param("HOME_ALT", REAL32, 488.0, -500.0, 9000.0, "m", "altitude AMSL of the home"))
    for p in P:
        assert len(p.name) <= 16, p.name
    return P


PARAMS = _declare()
BY_NAME = {p.name: i for i, p in enumerate(PARAMS)}


class ParamError(ValueError):
    pass


class ParamStore:
    def __init__(self):
        self.values = [self._coerce(p, p.default) for p in PARAMS]

    def __len__(self):
        return len(PARAMS)

    @staticmethod
    def _coerce(p: Param, v):
        v = float(v)
        if not math.isfinite(v):
            raise ParamError(f"{p.name}: value must be finite")
        if p.type == INT32:
            if v != int(v):
                raise ParamError(f"{p.name}: integer parameter, got {v}")
            v = int(v)
        else:
            v = f32(v)
        if not (p.min <= v <= p.max):
            raise ParamError(f"{p.name}: {v} outside [{p.min:g}, {p.max:g}] {p.unit}".rstrip())
        return v

    # persistence: a JSON object {name: value}, written atomically
    def save_file(self, path: str):
        import json
        import os
        d = os.path.dirname(os.path.abspath(path))
        os.makedirs(d, exist_ok=True)
        tmp = f"{path}.tmp{os.getpid()}"
        with open(tmp, "w") as f:
            json.dump({p.name: v for p, v in zip(PARAMS, self.values)}, f, indent=0)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)

    def load_file(self, path: str) -> list:
        """Load saved values; returns warnings (unknown names, refused values), loses nothing else."""
        import json
        with open(path) as f:
            try:
                d = json.load(f)
            except json.JSONDecodeError as e:
                raise ParamError(f"{path}: not a parameter file ({e})") from None
        if not isinstance(d, dict):
            raise ParamError(f"{path}: not a parameter file")
        warn = []
        for k, v in d.items():
            try:
                self.set(k, v)
            except (ParamError, TypeError, ValueError) as e:
                warn.append(f"{path}: {k}: {e}")
        return warn

    def index(self, name: str) -> int:
        if name not in BY_NAME:
            raise ParamError(f"unknown parameter {name!r}")
        return BY_NAME[name]

    def get(self, name: str):
        return self.values[self.index(name)]

    def set(self, name: str, value):
        i = self.index(name)
        self.values[i] = self._coerce(PARAMS[i], value)
        return self.values[i]

    # MAVLink wire encoding
    @staticmethod
    def encode(p: Param, v) -> float:
        if p.type == INT32:
            return struct.unpack("<f", struct.pack("<i", int(v)))[0]
        return float(v)

    @staticmethod
    def decode(p: Param, wire: float, wire_type: int):
        """PARAM_SET value -> number. INT32 parameters arrive bytewise (our declared encoding);
        a client that C-casts instead (ArduPilot style, e.g. MAVProxy) sends an integral float,
        whose bytes read as a huge or NaN-pattern integer: such a value is taken as the cast."""
        if p.type == INT32:
            b = struct.unpack("<i", struct.pack("<f", wire))[0]
            if p.min <= b <= p.max:
                return b
            if math.isfinite(wire) and wire == int(wire) and p.min <= wire <= p.max:
                return int(wire)
            return b
        return wire

    def gains(self) -> Gains:
        g = self.get
        return Gains(
            ctrl=g("CTRL_TYPE"),
            k={s: (g(f"{_PFX[s]}_K1"), g(f"{_PFX[s]}_K2")) for s in SUBSYSTEMS},
            kx=(g("X_K1"), g("X_K2")), ky=(g("Y_K1"), g("Y_K2")),
            rho={s: g(f"{_PFX[s]}_RHO") for s in SUBSYSTEMS},
            R={s: g(f"{_PFX[s]}_R") for s in SUBSYSTEMS},
            G={s: (g(f"{_PFX[s]}_G1"), g(f"{_PFX[s]}_G2")) for s in SUBSYSTEMS},
            ismc_form=g("ISMC_FORM"), mass=g("VEH_MASS"),
            J=(g("VEH_J_PHI"), g("VEH_J_THE"), g("VEH_J_PSI")), g=g("VEH_GRAV"),
            ref_bw=g("REF_BW"), ref_zeta=g("REF_ZETA"), tilt_max=math.radians(g("TILT_MAX")),
            asmc={s: tuple(g(f"{_PFX[s]}_AS_{k}") for k in ("LAM", "KS", "KAP1", "KAP2", "EPS1"))
                  for s in SUBSYSTEMS},
            hinf={s: (g(f"{_PFX[s]}_HI_A"), g(f"{_PFX[s]}_HI_B")) for s in ("phi", "theta", "psi")})


def gains_to_params(g: dict) -> dict:
    """Gain file layout (configs/gains/*.yaml) -> parameter names and values."""
    out = {}
    for s in SUBSYSTEMS:
        if s in g.get("k", {}):
            out[f"{_PFX[s]}_K1"], out[f"{_PFX[s]}_K2"] = g["k"][s]
    for ax in ("x", "y"):
        if ax in g.get("k", {}):
            out[f"{ax.upper()}_K1"], out[f"{ax.upper()}_K2"] = g["k"][ax]
    for s, v in (g.get("rho") or {}).items():
        out[f"{_PFX[s]}_RHO"] = v
    for s, v in (g.get("R") or {}).items():
        out[f"{_PFX[s]}_R"] = v
    for s, v in (g.get("G") or {}).items():
        out[f"{_PFX[s]}_G1"], out[f"{_PFX[s]}_G2"] = v
    for s, v in (g.get("asmc") or {}).items():
        for k in ("lambda", "k_s", "kappa1", "kappa2", "eps1"):
            if k in v:
                out[f"{_PFX[s]}_AS_{_ASMC_KEYS[k]}"] = v[k]
    for s, v in (g.get("hinf") or {}).items():
        for k in ("a", "b"):
            if k in v:
                out[f"{_PFX[s]}_HI_{k.upper()}"] = v[k]
    return out


_ASMC_KEYS = {"lambda": "LAM", "k_s": "KS", "kappa1": "KAP1", "kappa2": "KAP2", "eps1": "EPS1"}
