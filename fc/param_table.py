"""The FC's parameter table: every parameter declared once, with its metadata.

The table is the core declarations below (the controller choice, the nominal gains k1, k2 of
every subsystem and of the outer loop, the attitude filter, the vehicle, telemetry, missions,
home), with each controller plug-in's own declarations (fc/laws/) in the registry's order.
`python -m fc.param_table` prints it as the Markdown table of the README.

Types: REAL32 values are stored rounded to float32, so that what is read back over MAVLink is
exactly what the controller uses. INT32 values travel bytewise in PARAM_VALUE.param_value (the
MAVLink default, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).
"""
from __future__ import annotations

import math
import struct

from . import airframe, estimation, laws
from .common.files import FileError, read_regular, write_atomic
from .param_decl import INT32, PREFIX, REAL32, Param, Spec, f32, per_subsystem  # noqa: F401 (INT32, f32: re-exported)


def _declare():
    P = [Param("CTRL_TYPE", INT32, 0, min(laws.NAMES), max(laws.NAMES), "",
               "Controller: " + ", ".join(f"{k} {v}" for k, v in sorted(laws.NAMES.items())))]
    P += per_subsystem([
        Spec("K1", 11.0762, 0.0, 1e4, "1/s^2", "proportional gain k1 of the normalised double integrator (Table 2)"),
        Spec("K2", 7.9104, 0.0, 1e4, "1/s", "derivative gain k2 of the normalised double integrator (Table 2)")])
    for ax, (k1, k2) in (("X", (2.0, 2.4)), ("Y", (2.0, 5.0))):
        P.append(Param(f"{ax}_K1", REAL32, k1, 0.0, 1e3, "1/s^2", f"outer loop {ax.lower()}: k1"))
        P.append(Param(f"{ax}_K2", REAL32, k2, 0.0, 1e3, "1/s", f"outer loop {ax.lower()}: k2"))
    P += laws.subsystem_params()
    P += laws.global_params()
    P.append(Param("LMI_ALPHA", REAL32, 0.89, 1e-3, 100.0, "1/s",
                   "decay rate alpha of Proposition 2 that the pre-arm gain check requires: every "
                   "LMI loop's slowest pole faster than alpha / 2 (fc/gaincheck.py)"))
    P.append(Param("LMI_EPS", REAL32, 0.05, 1e-6, 1e3, "",
                   "eps of (34) for the ground station's certificates (gcs params upload); the "
                   "FC's check does not depend on it"))
    P.append(Param("LMI_ARM_CHK", INT32, 1, 0, 1, "",
                   "1: refuse to arm while gains fail the check; 0: warn only"))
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
    P.append(Param("FC_CTRL_RATE", REAL32, 1000.0, 50.0, 2000.0, "Hz",
                   "control rate on the simulation clock: the law runs on the first state at or after each "
                   "tick, the last command held in between (every state when they come slower); PX4's "
                   "counterpart is IMU_GYRO_RATEMAX, its inner loop's"))
    P.append(Param("TLM_RATE", REAL32, 50.0, 0.1, 1000.0, "Hz",
                   "telemetry rate in simulation time"))
    P.append(Param("MIS_SPEED", REAL32, 2.0, 0.1, 20.0, "m/s",
                   "cruise speed of plain waypoint missions, takeoff and return"))
    P.append(Param("LAND_SPEED", REAL32, 0.7, 0.1, 5.0, "m/s", "descent speed when landing"))
    P.append(Param("MIS_TAKEOFF_ALT", REAL32, 2.5, 0.2, 100.0, "m",
                   "takeoff altitude above home (TAKEOFF mode, NAV_TAKEOFF without one, missions "
                   "started on the ground); PX4's name, which MAVSDK and QGC set"))
    P.append(Param("RTL_RETURN_ALT", REAL32, 1.0, 0.0, 150.0, "m",
                   "RTL climbs to at least this height above home before it flies home (PX4's name)"))
    P.append(Param("OFB_LOSS_T", REAL32, 1.0, 0.1, 60.0, "s",
                   "offboard setpoint loss timeout (simulation time): then HOLD"))
    P.append(Param("NAV_DLL_ACT", INT32, 0, 0, 3, "",
                   "GCS data-link loss failsafe (PX4's): 0 none, 1 HOLD, 2 RTL, 3 LAND, after "
                   "COM_DL_LOSS_T s of wall time without a ground station's HEARTBEAT while armed; "
                   "set, arming needs a ground station"))
    P.append(Param("COM_DL_LOSS_T", REAL32, 10.0, 5.0, 300.0, "s",
                   "data-link loss timeout: wall time without a GCS HEARTBEAT (PX4's name)"))
    P.append(Param("COM_DLL_EXCEPT", INT32, 0, 0, 7, "",
                   "modes exempt from the data-link loss failsafe (bits, PX4's): 1 MISSION, 2 HOLD, 4 OFFBOARD"))
    P.append(Param("COM_HIL_LOSS_T", REAL32, 10.0, 0.0, 3600.0, "s",
                   "simulator loss failsafe: wall time without a HIL state while armed after which "
                   "the FC disarms (the sensors are gone: PX4's flight termination); 0: never"))
    P.append(Param("HOME_LAT", INT32, 473977420, -900000000, 900000000, "degE7",
                   "latitude of the local origin (GPS_GLOBAL_ORIGIN) for global frames"))
    P.append(Param("HOME_LON", INT32, 85455940, -1800000000, 1800000000, "degE7",
                   "longitude of the local origin"))
    P.append(Param("HOME_ALT", REAL32, 488.0, -500.0, 9000.0, "m", "altitude AMSL of the local origin"))
    P += airframe.params()
    P += estimation.params()
    return P


PARAMS = _declare()
BY_NAME = {p.name: i for i, p in enumerate(PARAMS)}
if len(BY_NAME) != len(PARAMS):
    raise ImportError("fc.param_table: a parameter is declared twice: "
                      + ", ".join(sorted({p.name for p in PARAMS if [q.name for q in PARAMS].count(p.name) > 1})))


def defaults(**over) -> dict:
    """Every parameter's value (default, as stored: float32 for REAL32), with some replaced."""
    d = dict(zip(BY_NAME, ParamStore().values))
    for k, v in over.items():
        if k not in d:
            raise ParamError(f"unknown parameter {k!r}")
        d[k] = v
    return d


class ParamError(ValueError):
    pass


def printable(text: str) -> str:
    """What is not printable ASCII written as an escape (a name with ESC or CR / LF in it)."""
    if text.isascii() and text.isprintable():
        return text
    return "".join(c if " " <= c <= "~" else repr(c)[1:-1] if c.isascii() else f"\\u{ord(c):04x}"
                   for c in text)


class ParamStore:
    def __init__(self):
        self.values = [self._coerce(p, p.default) for p in PARAMS]

    def __len__(self):
        return len(PARAMS)

    @staticmethod
    def _coerce(p: Param, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            try:
                v = float(v) if isinstance(v, str) else None
            except ValueError:
                v = None
            if v is None:
                raise ParamError(f"{p.name}: a number is needed")
        try:
            v = float(v)
        except OverflowError:
            raise ParamError(f"{p.name}: value out of range") from None
        if not math.isfinite(v):
            raise ParamError(f"{p.name}: value must be finite")
        if not (p.min <= v <= p.max):      # first: 1e39 does not fit a REAL32, 1e20 no INT32
            # as a person wrote it: a float32 from the wire has 7 significant digits (-11.0762,
            # not -11.076199531555176)
            shown = int(v) if p.type == INT32 and v == int(v) else f"{v:.7g}"
            raise ParamError(f"{p.name}: {shown} outside [{p.min:g}, {p.max:g}] {p.unit}".rstrip())
        if p.type == INT32:
            if v != int(v):
                raise ParamError(f"{p.name}: integer parameter, got {v}")
            v = int(v)
        else:
            v = f32(v)
            if not (p.min <= v <= p.max):  # rounded to float32 just beyond an end of the range
                v = f32(min(max(v, p.min), p.max))
        return v

    # persistence: a JSON object {name: value}, written atomically (a temporary file of an
    # unpredictable name in the same folder, removed on failure: fc.common.files)
    def save_file(self, path: str):
        import json
        body = json.dumps({p.name: v for p, v in zip(PARAMS, self.values)}, indent=0)
        write_atomic(path, body.encode())

    MAX_FILE = 1 << 20        # bytes: a parameter file is a few kB

    @staticmethod
    def read_file(path: str) -> dict:
        """A saved parameter file -> {name: value}, or ParamError saying why it is not one (any
        content: binary, huge, deeply nested, numbers beyond range)."""
        import json
        try:
            raw = read_regular(path, ParamStore.MAX_FILE, "parameter file")
        except FileError as e:          # a FIFO, a device, a directory, too large: refused at once
            raise ParamError(f"not a parameter file ({e})") from None
        try:
            d = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise ParamError(f"{path}: not a parameter file (not UTF-8 text)") from None
        except (ValueError, RecursionError) as e:     # JSONDecodeError, too many digits, nesting
            raise ParamError(f"{path}: not a parameter file ({type(e).__name__}: {str(e)[:80]})") from None
        if not isinstance(d, dict):
            raise ParamError(f"{path}: not a parameter file (a JSON object of name: value expected)")
        return d

    def load_file(self, path: str, strict: bool = False) -> list:
        """Load saved values; returns warnings (unknown names, refused values), loses nothing
        else. ParamError, with nothing changed, if the file is not a parameter file; with strict,
        also if a parameter it names is refused its value (all or nothing: a ground station's
        load is answered FAILED rather than half applied; unknown names stay warnings)."""
        d = self.read_file(path)
        warn, refused = [], []
        before = list(self.values)
        for k, v in d.items():
            try:
                self.set(str(k), v)
            except (ParamError, TypeError, ValueError, OverflowError) as e:
                w = f"{path}: {printable(str(k)[:40])}: {printable(str(e)[:120])}"
                warn.append(w)
                if str(k) in BY_NAME:
                    refused.append(f"{printable(str(k)[:40])}: {printable(str(e)[:80])}")
        if strict and refused:
            self.values = before
            raise ParamError(f"{len(refused)} value(s) refused, nothing loaded: " + "; ".join(refused[:3])
                             + (" ..." if len(refused) > 3 else ""))
        return warn

    def index(self, name: str) -> int:
        if name not in BY_NAME:
            raise ParamError(f"unknown parameter {printable(repr(name))}")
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

    def gains(self) -> dict:
        """Every parameter's value by name: what the controller is built from."""
        return dict(zip(BY_NAME, self.values))


def gains_to_params(g: dict) -> dict:
    """Gain file layout (configs/gains/*.yaml) -> parameter names and values. Sections: k (k1, k2
    per subsystem and for the outer loop x, y) and each controller's own (fc/laws, CONFIG)."""
    out = {}
    sections = {"k": ("K1", "K2")}
    for L in laws.LAWS:
        sections.update(L.CONFIG)
    for key, per_sub in (g or {}).items():
        if key not in sections:
            raise ParamError(f"unknown gain section {key!r} (known: {', '.join(sections)})")
        spec = sections[key]
        if not isinstance(per_sub, dict):
            raise ParamError(f"gain section {key!r} must map subsystems to values")
        for sub, v in per_sub.items():
            pre = PREFIX.get(sub) or (sub.upper() if key == "k" and sub in ("x", "y") else None)
            if pre is None:
                raise ParamError(f"gain section {key!r}: unknown subsystem {sub!r}")
            if isinstance(spec, str):
                out[f"{pre}_{spec}"] = v
            elif isinstance(spec, tuple):
                if not isinstance(v, (list, tuple)) or len(v) != len(spec):
                    raise ParamError(f"{key}.{sub}: {len(spec)} numbers expected")
                out.update({f"{pre}_{s}": x for s, x in zip(spec, v)})
            else:
                if not isinstance(v, dict):
                    raise ParamError(f"{key}.{sub}: a mapping of {', '.join(spec)} expected")
                for field, x in v.items():
                    if field not in spec:
                        raise ParamError(f"{key}.{sub}: unknown field {field!r} (known: {', '.join(spec)})")
                    out[f"{pre}_{spec[field]}"] = x
    return out


def markdown() -> str:
    """The parameter table of the README, from the declarations."""
    rows = ["| Name | Type | Default | Range | Unit | Meaning |", "|---|---|---|---|---|---|"]
    for p in PARAMS:
        rows.append(f"| `{p.name}` | {'INT32' if p.type == INT32 else 'REAL32'} | {p.default:g} | "
                    f"{p.min:g} .. {p.max:g} | {p.unit} | {p.desc.replace('|', chr(92) + '|')} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
