"""Loading and checking the simulator's YAML configuration."""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import yaml

from .dynamics import Vehicle
from .rotor_vehicle import RotorVehicle
from .sensors import SensorConfig
from .wind import WindConfig


class ConfigError(ValueError):
    pass


@dataclass
class SitlConfig:
    step: float
    seed: int
    vehicle: Vehicle
    initial_state: list
    wind: WindConfig
    sensors: SensorConfig | None = None     # set: the FC is sent sensors (HIL_SENSOR, HIL_GPS), not ODOMETRY

    @property
    def substeps(self) -> int:
        """Simulator steps per HIL exchange: 1 with ODOMETRY, h's per IMU sample with sensors."""
        return 1 if self.sensors is None else int(round(1.0 / (self.sensors.imu_rate * self.step)))

    @property
    def rotor_level(self) -> bool:
        """Whether the vehicle is rotor-level (motor commands in) rather than the paper's."""
        return isinstance(self.vehicle, RotorVehicle)

    def as_dict(self) -> dict:
        v = self.vehicle
        if self.rotor_level:
            vd = v.as_dict()
        else:
            vd = {k: getattr(v, k) for k in v.__dataclass_fields__}
        out = {"step": self.step, "seed": self.seed, "vehicle": vd,
               "initial_state": self.initial_state, "wind": self.wind.as_dict()}
        if self.sensors is not None:
            out["sensors"] = dataclasses.asdict(self.sensors)
        return out


def vehicle_from_dict(vd: dict):
    """The paper's vehicle (Table 1's keys), or a rotor-level one: `preset: NAME` (the vehicle of
    configs/vehicles/NAME.yaml, any other key given overriding its own, faults for example) or
    `model: rotors` with the keys of sitl/rotor_vehicle.py."""
    vd = dict(vd or {})
    if "preset" in vd:
        from fc.common.files import configs_dir
        name = vd.pop("preset")
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"vehicle.preset: a name of configs/vehicles/, got {name!r}")
        path = os.path.join(configs_dir(), "vehicles", f"{name}.yaml")
        if not os.path.exists(path):
            have = sorted(f[:-5] for f in os.listdir(os.path.dirname(path))
                          if f.endswith(".yaml")) if os.path.isdir(os.path.dirname(path)) else []
            raise ValueError(f"vehicle.preset: no vehicle {name!r} (configs/vehicles/ has: "
                             f"{', '.join(have) or 'none'})")
        base = load_yaml_mapping(path, "vehicle preset", error=ValueError).get("vehicle")
        if not isinstance(base, dict):
            raise ValueError(f"vehicle preset {path}: no vehicle: section")
        vd = {**base, **vd}
    model = vd.pop("model", "paper")
    if model == "rotors":
        if vd.pop("coriolis", "full") != "full":
            raise ValueError("vehicle.coriolis: a rotor-level body has its full gyroscopic term")
        return RotorVehicle.from_dict(vd)
    if model != "paper":
        raise ValueError(f"vehicle.model: 'paper' (Table 1, thrust and torques in) or 'rotors', "
                         f"got {model!r}")
    cor = vd.pop("coriolis", "none")
    if cor != "none":
        raise ValueError(f"vehicle.coriolis: only 'none' (C = 0) is modelled, got {cor!r}")
    return Vehicle.from_dict(vd)


def from_dict(d: dict | None) -> SitlConfig:
    d = dict(d or {})
    try:
        unknown = set(d) - {"step", "seed", "vehicle", "initial", "wind", "sensors"}
        if unknown:
            raise ValueError(f"unknown key(s): {sorted(unknown)}")
        step = float(d.get("step", 0.001))
        if not 0 < step <= 0.1:
            raise ValueError(f"step must be in (0, 0.1] s, got {step}")
        if abs(step * 1e6 - round(step * 1e6)) > 1e-6:
            raise ValueError("step must be a whole number of microseconds")
        veh = vehicle_from_dict(d.get("vehicle"))
        ini = d.get("initial") or {}
        pos = [float(x) for x in ini.get("position", [2.0, 3.0, 0.0])]
        eul = [float(x) for x in ini.get("euler", [0.0, 0.0, 0.0])]
        if len(pos) != 3 or len(eul) != 3:
            raise ValueError("initial.position and initial.euler need 3 numbers each")
        if pos[2] < 0:
            raise ValueError("initial.position z must be >= 0 (z is up; the ground is z = 0)")
        state = pos + [0.0, 0.0, 0.0] + eul + [0.0, 0.0, 0.0]
        wind = WindConfig.from_dict(d.get("wind"))
        seed = d.get("seed", 1)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= 2 ** 32 - 1:
            raise ValueError(f"seed {seed!r}: a gust seed is a whole number from 0 to {2 ** 32 - 1}")
        sensors = sensors_from_dict(d.get("sensors"), step)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"sitl config: {e}") from None
    return SitlConfig(step, seed, veh, state, wind, sensors)


def sensors_from_dict(sd, step: float):
    """`sensors:` absent, null or {enabled: false}: none (the FC gets the true state); a mapping
    (any key of sitl/sensors.py's SensorConfig overriding the Iris's defaults): the FC gets
    sensors at imu_rate, which must be a whole number of simulator steps per sample."""
    if sd is None:
        return None
    if not isinstance(sd, dict):
        raise ValueError(f"sensors: a mapping (or null), got {sd!r}")
    sd = dict(sd)
    if not sd.pop("enabled", True):
        return None
    c = SensorConfig.from_dict(sd)
    n = 1.0 / (c.imu_rate * step)
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise ValueError(f"sensors.imu_rate {c.imu_rate:g} Hz: its interval must be a whole number of "
                         f"simulator steps ({step * 1e3:g} ms), e.g. {1.0 / step:g}, {0.5 / step:g} or "
                         f"{0.25 / step:g} Hz")
    for k in ("mag_rate", "baro_rate", "gps_rate"):
        if getattr(c, k) > c.imu_rate:
            raise ValueError(f"sensors.{k} {getattr(c, k):g} Hz: above imu_rate {c.imu_rate:g} Hz "
                             "(each sample travels with an IMU sample)")
    return c


MAX_YAML_BYTES = 16 << 20      # a config is a few kB; a trajectory table a few MB at most
MAX_YAML_NODES = 1_000_000     # nodes after aliases are expanded (an alias bomb is billions)


def _expanded(node, memo) -> int:
    """Nodes of a composed YAML document with every alias expanded, counted without expanding."""
    k = id(node)
    if k in memo:
        return memo[k]
    memo[k] = 1                 # (a recursive alias counts once: the constructor refuses it)
    if isinstance(node, yaml.MappingNode):
        n = 1 + sum(_expanded(a, memo) + _expanded(b, memo) for a, b in node.value)
    elif isinstance(node, yaml.SequenceNode):
        n = 1 + sum(_expanded(c, memo) for c in node.value)
    else:
        n = 1
    memo[k] = n
    return n


def safe_yaml(text, what: str):
    """yaml.safe_load, with the document's size after alias expansion bounded (ValueError)."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        n = _expanded(node, {})
        if n > MAX_YAML_NODES:
            raise ValueError(f"{what}: {n:.3g} values once its aliases are expanded (at most "
                             f"{MAX_YAML_NODES:g}): an alias bomb, or not a config")
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml_mapping(path: str, what: str = "config", error=ConfigError) -> dict:
    """A YAML file whose top level is a mapping (empty file: {}), or `error` saying why not: only
    a regular file of at most MAX_YAML_BYTES, its aliases expanded to at most MAX_YAML_NODES."""
    from fc.common.files import FileError, read_regular
    try:
        raw = read_regular(path, MAX_YAML_BYTES, what)
        d = safe_yaml(raw.decode("utf-8"), f"{what} {path}")
    except FileError as e:
        raise error(str(e)) from None
    except OSError as e:
        raise error(f"cannot read {what} {path}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise error(f"{what} {path} is not text (UTF-8)") from None
    except (yaml.YAMLError, RecursionError) as e:
        raise error(f"{what} {path} is not valid YAML: {e}") from None
    except ValueError as e:
        raise error(str(e)) from None
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise error(f"{what} {path}: expected a mapping at the top level")
    return d


def load(path: str | None) -> SitlConfig:
    if path is None:
        return from_dict({})
    return from_dict(load_yaml_mapping(path, "sitl config"))
