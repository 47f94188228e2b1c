"""What an experiment produced, as objects that mirror results.json: one `RunResult` per
controller (its scores from the telemetry log, how the flight went, its checks, its truth log's
summary, its promise), and the `ExperimentResult` around them. `to_dict()` is results.json."""
from __future__ import annotations

from dataclasses import dataclass, field

from gcs.link.jsonio import json_safe

FLIGHT_KEYS = ("wall_seconds", "flight_wall_seconds", "simulated_seconds", "real_time_factor",
               "exit_codes", "tlog", "truth", "messages_received",
               # a run with a counterpart not ours (gcs.runs.px4, gcs.runs.external)
               "autopilot", "frame", "params", "set_params", "speed", "refusals_before_arming", "simulator")


@dataclass
class RunResult:
    """One controller's run. scores: gcs.analysis.tlog.analyze's (every index of every group,
    energy); flight: the wall-clock figures, exit codes and file names; then what the
    experiment adds once every run has flown."""
    scores: dict
    flight: dict
    checks: dict = field(default_factory=dict)
    truth_log: dict | None = None
    promise: dict | None = None
    health: dict | None = None           # gcs.analysis.flags.health: what the flags read
    flags: list = field(default_factory=list)     # gcs.analysis.flags.flags: what went wrong

    @property
    def failed(self) -> bool:
        return any(f.get("severity") == "failure" for f in self.flags)

    def indices(self, group: str) -> dict | None:
        return self.scores.get(group)

    @property
    def energy(self):
        return self.scores.get("energy")

    def to_dict(self) -> dict:
        d = {k: self.scores[k] for k in self.scores}
        d.update(self.flight)
        d["checks"] = self.checks
        if self.truth_log is not None:
            d["truth_log"] = self.truth_log
        if self.promise is not None:
            d["promise"] = self.promise
        if self.health is not None:
            d["health"] = self.health
        d["flags"] = list(self.flags)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RunResult":
        flight = {k: d[k] for k in FLIGHT_KEYS if k in d}
        extra = {"checks", "truth_log", "promise", "health", "flags"}
        scores = {k: v for k, v in d.items() if k not in flight and k not in extra}
        return cls(scores, flight, d.get("checks") or {}, d.get("truth_log"), d.get("promise"), d.get("health"),
                   list(d.get("flags") or []))


# results.json's layout: its version says which readers understand it (1: the layout of
# docs/RESULTS.md, "What an experiment does"); a change of a key's meaning raises it
SCHEMA_VERSION = 1


@dataclass
class ExperimentResult:
    experiment: str
    title: str
    config: str
    duration: float
    seed: int
    step: float
    controllers: dict                    # name -> RunResult, in the order flown
    gain_certificates: dict
    parameters: dict
    wind: dict
    hover_energy_floor: float
    paper: dict
    open_constants: list
    gusts: dict
    wall_time: dict | None = None
    notes: list = field(default_factory=list)
    vehicle: dict | None = None          # a rotor-level vehicle's description (None: the paper's)
    truth_logs: dict | None = None       # {"bytes": {controller: size}, "kept": whether they stay}

    def to_dict(self) -> dict:
        d = {"schema_version": SCHEMA_VERSION, "gusts": self.gusts, "experiment": self.experiment, "title": self.title, "config": self.config,
             "duration": self.duration, "seed": self.seed, "step": self.step,
             "controllers": {c: r.to_dict() for c, r in self.controllers.items()},
             "gain_certificates": self.gain_certificates, "parameters": dict(self.parameters),
             "wind": self.wind, "hover_energy_floor": self.hover_energy_floor, "paper": self.paper,
             "open_constants": self.open_constants}
        if self.notes:
            d["notes"] = list(self.notes)
        if self.vehicle:
            d["vehicle"] = self.vehicle
        if self.truth_logs is not None:
            d["truth_logs"] = self.truth_logs
        d = json_safe(d)
        if self.wall_time is not None:
            d["wall_time"] = self.wall_time
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ExperimentResult":
        """results.json read back."""
        return cls(experiment=d["experiment"], title=d.get("title", ""), config=d.get("config", ""),
                   duration=d["duration"], seed=d["seed"], step=d["step"],
                   controllers={c: RunResult.from_dict(r) for c, r in d["controllers"].items()},
                   gain_certificates=d.get("gain_certificates") or {}, parameters=d.get("parameters") or {},
                   wind=d["wind"], hover_energy_floor=d["hover_energy_floor"], paper=d.get("paper") or {},
                   open_constants=d.get("open_constants") or [], gusts=d.get("gusts") or {},
                   wall_time=d.get("wall_time"), notes=list(d.get("notes") or []), vehicle=d.get("vehicle"),
                   truth_logs=d.get("truth_logs"))
