"""The parameter microservice: PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by name or index), PARAM_SET
(always answered with the value in force; a refusal says why in a STATUSTEXT first), INT32
values bytewise; persistence (`fc --storage`, written atomically on every change) and
MAV_CMD_PREFLIGHT_STORAGE (0 load, 1 save, 2 reset to defaults; refused while armed; a load
applies all of a file's valid values or none). A PARAM_SET whose param_type is not the
parameter's is refused. A list request is answered with the whole list at once (in the order
of the requests, so a flight stays deterministic); a flood in one datagram makes one list
(fc.common.link serves a request repeated within a datagram once, and at most
MAX_PER_DATAGRAM messages of it).
A change is applied to the commander's controller and then to every service that has
on_params(); a ValueError there refuses the change and the old value stays in force."""
from __future__ import annotations

from ..mavconst import ACCEPTED, DENIED, FAILED, TEMPORARILY_REJECTED, UNSUPPORTED
from ..param_table import PARAMS, ParamError, ParamStore
from .base import R, Service, param_name

TYPE_NAMES = {R.MAV_PARAM_TYPE_INT32: "INT32", R.MAV_PARAM_TYPE_REAL32: "REAL32"}


class Params(Service):
    NAME = "params"
    MESSAGES = {"PARAM_REQUEST_LIST": "request_list", "PARAM_REQUEST_READ": "request_read",
                "PARAM_SET": "param_set"}
    COMMANDS = {R.MAV_CMD_PREFLIGHT_STORAGE: "storage"}
    CAPABILITIES = R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE

    def __init__(self, ctx):
        super().__init__(ctx)
        self.store = ctx.params
        self.path = ctx.storage

    def send_param(self, i: int):
        p = PARAMS[i]
        v = self.store.values[i]
        self.out.send(self.mav.param_value_encode(p.name.encode(), ParamStore.encode(p, v), p.type,
                                                  len(PARAMS), i))

    def request_list(self, m, now):
        for i in range(len(PARAMS)):
            self.send_param(i)

    def request_read(self, m, now):
        if m.param_index >= 0:
            if m.param_index < len(PARAMS):
                self.send_param(m.param_index)
            return
        try:
            self.send_param(self.store.index(param_name(m.param_id)))
        except ParamError:
            pass   # unknown name: no answer, as the spec says

    def apply(self):
        """The values now in the store, to every subscriber: the flight's controller and the gain
        check (the commander's), then each service that has on_params (ValueError: refused)."""
        for sub in self.ctx.commander.subscribers():
            sub.on_params(self.store)
        for s in self.ctx.router.services:
            if hasattr(s, "on_params"):
                s.on_params(self.store)

    def param_set(self, m, now):
        name = param_name(m.param_id)
        try:
            i = self.store.index(name)
        except ParamError:
            self.out.text(f"PARAM_SET: unknown parameter {name}", R.MAV_SEVERITY_WARNING)
            return
        p = PARAMS[i]
        try:
            if m.param_type != p.type:
                raise ParamError(f"{name} is {TYPE_NAMES[p.type]}; PARAM_SET says "
                                 f"{TYPE_NAMES.get(m.param_type, f'type {m.param_type}')}")
            value = ParamStore.decode(p, m.param_value, m.param_type)
            if p.name == "CTRL_TYPE" and self.ctx.commander.armed and value != self.store.values[i]:
                raise ParamError("CTRL_TYPE cannot change while armed")
            old = self.store.values[i]
            self.store.set(name, value)
            try:
                self.apply()
            except ValueError as e:
                self.store.values[i] = old
                self.apply()
                raise ParamError(f"{name}: {e}") from None
            self.save()
        except ParamError as e:
            self.out.text(f"Refused: {e}", R.MAV_SEVERITY_WARNING)
        self.send_param(i)    # answered in every case, with the value now in force

    def save(self) -> bool:
        if not self.path:
            return False
        try:
            self.store.save_file(self.path)
            return True
        except OSError as e:
            self.out.text(f"Parameters not saved: {e.strerror}", R.MAV_SEVERITY_ERROR)
            return False

    def storage(self, cmd, p, m, now):
        action = int(p[0])
        if self.ctx.commander.armed:
            self.out.text("Storage refused while armed", R.MAV_SEVERITY_WARNING)
            return TEMPORARILY_REJECTED
        if action == 1:
            if not self.path:
                self.out.text("No parameter storage file (fc --storage)", R.MAV_SEVERITY_WARNING)
                return DENIED
            return ACCEPTED if self.save() else FAILED
        if action == 0:
            if not self.path:
                self.out.text("No parameter storage file (fc --storage)", R.MAV_SEVERITY_WARNING)
                return DENIED
            old = list(self.store.values)
            try:
                warns = self.store.load_file(self.path, strict=True)
                self.apply()
            except (OSError, ParamError, ValueError) as e:
                self.store.values = old      # all or nothing
                self.apply()
                self.out.text(f"Parameters not loaded: {getattr(e, 'strerror', None) or e}",
                              R.MAV_SEVERITY_ERROR)
                return FAILED
            for w in warns[:5]:
                self.out.text(w[-120:], R.MAV_SEVERITY_WARNING)
            if len(warns) > 5:
                self.out.text(f"... and {len(warns) - 5} more values refused", R.MAV_SEVERITY_WARNING)
            return ACCEPTED
        if action == 2:
            self.store.values = ParamStore().values
            self.apply()
            self.save()
            self.out.text("Parameters reset to defaults")
            return ACCEPTED
        return UNSUPPORTED
