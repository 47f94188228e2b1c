"""The FC's pre-arm gain check: is each loop's nominal closed loop certified by (34)?

Each subsystem flies, on its sliding surface or as its nominal part, the PD-like closed loop
e'' = -k1 e - k2 e' of the normalised double integrator (Table 2's gains; the laws' linear parts:
`linear(p, sub, q)` of a law plug-in, else its K1, K2). Condition (34) of Proposition 2 has a
solution P for these gains if and only if every pole of A - B K has real part < -alpha / 2
(gcs/design/lmi.py gives the proof: with X = P^-1 it is a Lyapunov inequality for A - B K + alpha / 2 I),
whatever eps. So the check is exact, needs no solver and costs microseconds: the slowest pole of
s^2 + k2 s + k1.

  z, phi, theta, psi  inside the LMI: need decay > alpha / 2, alpha = LMI_ALPHA
  x, y (outer loop)   outside it, as in the paper: need decay > 0 (stable); their decay against
                      alpha / 2 is reported, not required (Table 2's y gains decay at 0.438 /s,
                      just under 0.89 / 2)

With LMI_ARM_CHK = 1 arming is refused while a loop fails (a pre-arm check, as PX4's); 0 only warns.
The ground station's certificates (gcs synth, with the margin and the bound) stay the proof.
"""
from __future__ import annotations

import math

from .mavconst import INFO, WARNING

from .param_decl import PREFIX, SUBSYSTEMS, input_gain      # light: the ground station's LMI code imports this

LMI_LOOPS = SUBSYSTEMS
OUTER_LOOPS = ("x", "y")
LOOPS = LMI_LOOPS + OUTER_LOOPS


def decay(k1: float, k2: float) -> float:
    """-max Re(pole) of s^2 + k2 s + k1, the closed loop of e'' = -k1 e - k2 e'."""
    disc = k2 * k2 - 4.0 * k1
    return (k2 - math.sqrt(disc)) / 2.0 if disc >= 0 else k2 / 2.0


def nominal_gains(p) -> dict:
    """{loop: (k1, k2)} of the normalised closed loops under the controller CTRL_TYPE of p."""
    from . import laws
    ctrl = int(p["CTRL_TYPE"])
    out = {}
    for sub in SUBSYSTEMS:
        L = laws.law_for(ctrl, sub)
        lin = getattr(L, "linear", None)
        if lin is not None:
            out[sub] = tuple(float(x) for x in lin(p, sub, input_gain(p, sub)))
        else:
            out[sub] = (float(p[f"{PREFIX[sub]}_K1"]), float(p[f"{PREFIX[sub]}_K2"]))
    for ax in ("X", "Y"):
        out[ax.lower()] = (float(p[f"{ax}_K1"]), float(p[f"{ax}_K2"]))
    return out


def check(p) -> dict:
    """The verdict for the parameter values p (a mapping name -> value, every parameter):
    {"ok", "alpha", "loops": {loop: {k1, k2, decay, need, ok, lmi}}, "failed": [loops], "text"}."""
    alpha = float(p["LMI_ALPHA"])
    loops, failed = {}, []
    for name, (k1, k2) in nominal_gains(p).items():
        d = decay(k1, k2)
        lmi = name in LMI_LOOPS
        need = alpha / 2.0 if lmi else 0.0
        ok = bool(d > need)
        loops[name] = {"k1": k1, "k2": k2, "decay": d, "need": need, "ok": ok, "lmi": lmi,
                       "certified": bool(d > alpha / 2.0)}
        if not ok:
            failed.append(name)
    return {"ok": not failed, "alpha": alpha, "loops": loops, "failed": failed, "text": summary(loops, failed, alpha)}


def summary(loops, failed, alpha) -> str:
    """One STATUSTEXT-sized line (50 characters is MAVLink's; longer texts are chunked by the FC)."""
    if failed:
        parts = []
        for n in failed:
            v = loops[n]
            parts.append(f"{n} k=({v['k1']:.4g},{v['k2']:.4g}) decays {v['decay']:.3g}/s, "
                         f"needs >{v['need']:.3g}")
        return f"Preflight Fail: gains not certified at LMI_ALPHA {alpha:g}: " + "; ".join(parts)
    slow = min((n for n in loops if loops[n]["lmi"]), key=lambda n: loops[n]["decay"])
    return (f"Gains certified by (34) at LMI_ALPHA {alpha:g}: slowest {slow} decays "
            f"{loops[slow]['decay']:.3g}/s > {alpha / 2:.3g}/s")


class GainCheck:
    """The pre-arm check kept up with the parameters (a subscriber: on_params): said when the
    gains fail it and when they pass again; `ok`, `text` and `result` (check's) for arming,
    SYS_STATUS's pre-arm bit and MAV_CMD_RUN_PREARM_CHECKS."""

    def __init__(self, params, say):
        self.say = say                  # say(text, severity)
        self.result = check(params.gains())

    @property
    def ok(self) -> bool:
        return self.result["ok"]

    @property
    def text(self) -> str:
        return self.result["text"]

    def say_if_failing(self):
        if not self.ok:
            self.say(self.text, WARNING)

    def on_params(self, store):
        was = self.ok
        self.result = check(store.gains())
        if not self.ok:
            self.say(self.text, WARNING)
        elif not was:
            self.say(self.text, INFO)
