"""The router: it offers each GCS message to the services that declare it (fc/services), hands the
commander's events to the services that listen for them, finds the service that answers a
command or builds a message, and ticks the services on the wall clock. A message addressed to
another system or component is dropped (and counted); one that makes a service fail is
reported, never fatal."""
from __future__ import annotations

import math

from .services.base import R


class Router:
    def __init__(self, services, sysid: int, out, compid: int = 1):
        self.services = services
        self.sysid = sysid
        self.compid = compid
        self.out = out
        self.not_for_us = 0
        self.errors = 0
        self.messages, self.commands, self.providers, self.events = {}, {}, {}, {}
        self.capabilities = 0
        for s in services:
            for t, meth in s.MESSAGES.items():
                self.messages.setdefault(t, []).append(getattr(s, meth))
            for table, decl in ((self.commands, s.COMMANDS), (self.providers, s.PROVIDES)):
                for key, meth in decl.items():
                    if key in table:
                        raise ValueError(f"{type(s).__name__}: {key} is claimed by two services")
                    table[key] = getattr(s, meth)
            for e, meth in s.EVENTS.items():
                self.events.setdefault(e, []).append(getattr(s, meth))
            self.capabilities |= s.CAPABILITIES

    def handle(self, m, now: float):
        """Serve one GCS message; a message that makes a handler fail is reported, not fatal."""
        try:
            tgt_sys = getattr(m, "target_system", None)
            tgt_comp = getattr(m, "target_component", None)
            if tgt_sys not in (None, 0, self.sysid) or tgt_comp not in (None, 0, self.compid):
                self.not_for_us += 1
                return
            for fn in self.messages.get(m.get_type(), ()):
                fn(m, now)
        except Exception as e:   # noqa: BLE001 - a bad message must never stop the autopilot
            self.errors += 1     # a handler that did not check its input: counted, reported
            self.out.text(f"{m.get_type()} rejected: {type(e).__name__}: {e}", R.MAV_SEVERITY_ERROR)

    def event(self, ev):
        """One of the commander's events, in the order it happened."""
        if ev[0] == "text":
            self.out.text(ev[1], ev[2])
            return
        for fn in self.events.get(ev[0], ()):
            fn(*ev[1:])

    def send_message(self, msgid) -> bool:
        fn = self.providers.get(msgid)
        if fn is None:
            return False
        fn()
        return True

    def tick(self, now: float) -> float:
        """Every service's wall-clock work; returns when the next is due."""
        nxt = math.inf
        for s in self.services:
            nxt = min(nxt, s.tick(now))
        return nxt
