"""A scripted, deterministic flight of a real `fc` process: this script is both its simulator and
its ground station, and records everything the FC says on both links.

Lockstep makes the flight deterministic: the script steps the simulator itself, and every
ground-station action happens between two HIL steps, closed by a TIMESYNC barrier (the FC answers
it after everything sent before it), so each message acts on a known step. What the FC sends on
the GCS link is recorded as parsed messages (HEARTBEAT, paced by the wall clock, and the
wall-clock fields of SYSTEM_TIME, HOME_POSITION and GPS_GLOBAL_ORIGIN are left out), what it
answers on the HIL link as the digest of every answer, and the simulator's truth rows as theirs.

The scenario touches every microservice: parameters (list, read, set, refused), commands and
their refusals, message intervals and requests, a plain waypoint mission (upload, download, set
current, AUTO, RTL, landing), takeoff, offboard setpoints and their loss, LAND, and a timed
trajectory mission flown by each of the five controllers (the compiled fast path).

    python tests/fc_scenario.py record FILE.json.gz     # write a trace
    python tests/fc_scenario.py compare FILE.json.gz    # fly again, compare, say where it differs
tests/test_fc_scenario.py compares a flight with the trace recorded before the autopilot was
split into a commander and services (tests/data/fc_scenario.json.gz).
"""
from __future__ import annotations

import gzip
import hashlib
import json
import math
import os
import socket
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fc import protocol_version  # noqa: E402,F401  (registers PROTOCOL_VERSION, which pymavlink lacks)

R = mavlink
WALL_FIELDS = {"SYSTEM_TIME": ("time_unix_usec",), "HOME_POSITION": ("time_usec",),
               "GPS_GLOBAL_ORIGIN": ("time_usec",)}


def _canon(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    if isinstance(v, (list, tuple)):
        return [_canon(x) for x in v]
    if isinstance(v, (bytes, bytearray)):
        return v.hex()
    return v


class Driver:
    def __init__(self, fc_cmd, sitl_cfg, seed):
        from sitl.simulator import Simulator
        from fc.common import hilcodec
        self.gs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gs.bind(("127.0.0.1", 0))
        self.gport = self.gs.getsockname()[1]
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        self.hport = probe.getsockname()[1]
        probe.close()
        self.hs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.hs.bind(("127.0.0.1", 0))
        env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.fc = subprocess.Popen([*fc_cmd, "--hil", f"udpin:127.0.0.1:{self.hport}", "--gcs",
                                    f"udpout:127.0.0.1:{self.gport}", "--no-storage"], env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True
        self.fc_addr = None
        self.trace = []              # GCS messages, canonical
        self.answers = hashlib.sha256()
        self.truth = hashlib.sha256()
        self.n_answers = 0
        self.sim = Simulator(sitl_cfg, seed=seed)
        self.codec = hilcodec.Codec(1, 25)
        self.recording = False
        self.barrier_id = 0
        self.frame = None
        self.log = []

    # ------------------------------------------------------------------ GCS side
    def _take(self, data):
        out = []
        self.rx.buf = bytearray()
        try:
            msgs = self.rx.parse_buffer(data) or []
        except Exception:   # noqa: BLE001 - a broken datagram is recorded as such
            msgs = []
            if self.recording:
                self.trace.append(["BROKEN", data.hex()])
        for m in msgs:
            t = m.get_type()
            if t == "HEARTBEAT" or t == "BAD_DATA":
                continue
            if self.recording:
                d = {k: _canon(getattr(m, k)) for k in m.get_fieldnames()
                     if k not in WALL_FIELDS.get(t, ())}
                self.trace.append([t, d])
            out.append(m)
        return out

    def drain(self, timeout=0.0):
        """Everything the FC has sent so far; with timeout, wait that long for the first."""
        got = []
        self.gs.settimeout(timeout if timeout > 0 else None)
        self.gs.setblocking(timeout > 0)
        while True:
            try:
                data, addr = self.gs.recvfrom(65535)
            except (BlockingIOError, socket.timeout):
                return got
            self.fc_addr = addr
            got += self._take(data)
            self.gs.setblocking(False)

    def send(self, msg):
        self.gs.sendto(msg.pack(self.mav), self.fc_addr)

    def barrier(self, timeout=10.0):
        """TIMESYNC with a fresh ts1: when its answer is in, everything before it was handled."""
        self.barrier_id += 1
        ts1 = 1_000_000 + self.barrier_id
        self.send(self.mav.timesync_encode(0, ts1))
        return self.wait(lambda m: m.get_type() == "TIMESYNC" and m.ts1 == ts1, timeout)

    def wait(self, pred, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for m in self.drain(timeout=0.05):
                if pred(m):
                    return m
        raise RuntimeError("the FC did not answer")

    def command(self, cmd, *p, kind="LONG"):
        p = list(p) + [0.0] * (7 - len(p))
        if kind == "LONG":
            self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))
        else:
            self.send(self.mav.command_int_encode(1, 1, R.MAV_FRAME_GLOBAL_INT, cmd, 0, 0, *p[:4],
                                                  int(p[4]), int(p[5]), p[6]))
        self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        self.barrier()

    def param_set(self, name, value, ptype=R.MAV_PARAM_TYPE_REAL32):
        import struct
        wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if ptype == R.MAV_PARAM_TYPE_INT32 else value
        self.send(self.mav.param_set_encode(1, 1, name.encode(), wire, ptype))
        self.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)
        self.barrier()

    def upload(self, items):
        self.send(self.mav.mission_count_encode(1, 1, len(items), 0))
        while True:
            m = self.wait(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
            if m.get_type() == "MISSION_ACK":
                break
            self.send(items[m.seq].to_msg(self.mav, 1, 1))
        self.barrier()

    def download(self):
        self.send(self.mav.mission_request_list_encode(1, 1, 0))
        n = self.wait(lambda m: m.get_type() == "MISSION_COUNT").count
        for i in range(n):
            self.send(self.mav.mission_request_int_encode(1, 1, i, 0))
            self.wait(lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == i)
        self.send(self.mav.mission_ack_encode(1, 1, 0, 0))
        self.barrier()

    def setpoint(self, pos=None, vel=None, yaw=0.0):
        mask = 0
        if pos is None:
            mask |= 0x7
            pos = (0.0, 0.0, 0.0)
        if vel is None:
            mask |= 0x38
            vel = (0.0, 0.0, 0.0)
        mask |= 0x1C0 | 0x800
        self.send(self.mav.set_position_target_local_ned_encode(
            0, 1, 1, R.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, 0, 0, 0, yaw, 0))
        self.barrier()

    # ------------------------------------------------------------------ HIL side
    def start(self):
        self.wait(lambda m: True, timeout=30)        # a heartbeat: the FC is up
        self.frame = self.codec.state(self.sim.time_usec, self.sim.state)
        self.step(1)
        self.drain(timeout=0.2)
        self.recording = True

    def step(self, n):
        for _ in range(n):
            self.hs.sendto(self.frame, ("127.0.0.1", self.hport))
            self.hs.settimeout(10.0)
            while True:
                d = self.hs.recv(65535)
                code, nxt = self.sim.exchange(d, self.codec)
                if code == 1:
                    break
            self.answers.update(d)
            self.n_answers += 1
            self.truth.update(self.sim.row.tobytes())
            self.frame = nxt
            self.drain()

    def until(self, t):
        """Step the simulator to simulation time t (s)."""
        self.step(max(0, int(round(t * 1000)) - self.sim.k))

    def close(self):
        self.fc.send_signal(2)
        try:
            out = self.fc.communicate(timeout=10)[0]
        except subprocess.TimeoutExpired:
            self.fc.kill()
            out = self.fc.communicate()[0]
        self.gs.close()
        self.hs.close()
        return out


def plain_mission():
    from fc.mission_encoding import Item
    F = R.MAV_FRAME_LOCAL_NED

    def it(seq, cmd, x=0.0, y=0.0, z=0.0, p1=0.0, p2=0.0, p4=float("nan"), frame=F):
        return Item(seq, frame, cmd, 0, 1, p1, p2, 0.0, p4, int(round(x * 1e4)), int(round(y * 1e4)), z)
    return [it(0, R.MAV_CMD_NAV_TAKEOFF, 2.0, -3.0, -1.5),
            it(1, R.MAV_CMD_DO_CHANGE_SPEED, p2=3.0, frame=R.MAV_FRAME_MISSION),
            it(2, R.MAV_CMD_NAV_WAYPOINT, 3.5, -3.0, -1.5, p1=0.5),
            it(3, R.MAV_CMD_NAV_WAYPOINT, 3.5, -1.5, -2.0, p4=30.0),
            it(4, R.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=R.MAV_FRAME_MISSION)]


def scenario(d: Driver):
    from gcs.config.trajectories import Circle, mission_items
    INT32 = R.MAV_PARAM_TYPE_INT32
    d.start()
    d.until(0.05)
    # parameters
    d.param_set("TLM_RATE", 10.0)
    d.send(d.mav.param_request_read_encode(1, 1, b"Z_K1", -1))
    d.send(d.mav.param_request_read_encode(1, 1, b"", 5))
    d.send(d.mav.param_request_read_encode(1, 1, b"NO_SUCH", -1))
    d.barrier()
    d.send(d.mav.param_request_list_encode(1, 1))
    d.barrier()
    d.param_set("Z_K1", -5.0)                       # out of range: refused, answered
    d.param_set("CTRL_TYPE", 9, INT32)              # out of range
    d.send(d.mav.param_set_encode(1, 1, b"NOT_A_PARAM", 1.0, R.MAV_PARAM_TYPE_REAL32))
    d.barrier()
    d.param_set("OFB_LOSS_T", 0.5)
    d.until(0.1)
    # commands, message intervals and requests
    d.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    d.command(R.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1)
    d.command(R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    d.command(R.MAV_CMD_GET_HOME_POSITION)
    d.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    d.command(R.MAV_CMD_REQUEST_MESSAGE, 9999)
    d.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 500000)
    d.command(R.MAV_CMD_GET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    d.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ATTITUDE, -1)
    d.command(R.MAV_CMD_GET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ATTITUDE)
    d.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100000)
    d.command(R.MAV_CMD_PREFLIGHT_STORAGE, 1)       # no storage file: denied
    d.command(R.MAV_CMD_MISSION_START)              # no mission
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)   # MISSION, no mission
    d.command(R.MAV_CMD_DO_SET_MODE, 0, 4, 3)                                       # no custom flag
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 77)
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)      # POSCTL: no sticks
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)      # AUTO without a sub mode (ArduCopter's GUIDED)
    d.command(R.MAV_CMD_NAV_LAND)                   # not armed
    d.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 490.0)   # not armed: selects TAKEOFF
    d.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)     # 5 m AMSL: below home, refused
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)   # back to HOLD
    d.command(R.MAV_CMD_NAV_LOITER_UNLIM)           # unsupported
    d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)    # arm in HOLD on the ground: idle
    d.until(0.3)
    d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    d.send(d.mav.timesync_encode(0, 42))
    d.barrier()
    # a plain waypoint mission: upload, download, AUTO, arm; set current; RTL lands it
    d.upload(plain_mission())
    d.download()
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)
    d.until(0.5)
    d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    d.until(2.5)
    d.param_set("CTRL_TYPE", 1, INT32)              # refused while armed
    d.param_set("Z_K1", 11.5)                        # a gain change in flight
    d.until(3.0)
    d.send(d.mav.mission_set_current_encode(1, 1, 3))
    d.barrier()
    d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0)    # in the air: denied
    d.until(3.5)
    d.send(d.mav.set_mode_encode(1, 1, 4 << 16 | 3 << 24))   # SET_MODE HOLD: the mission pauses
    d.barrier()
    d.until(4.0)
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)  # resumes at item 3
    d.until(4.5)
    d.upload(plain_mission()[:2])                   # refused while flying
    d.until(20.0)                                    # RTL lands and disarms
    d.param_set("Z_K1", 11.0762)
    # takeoff, offboard, loss of setpoints, land
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)
    d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    d.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 490.0, kind="INT")
    d.until(23.0)
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)   # no setpoints yet
    d.setpoint(pos=(2.5, -3.0, -2.0))
    d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
    for k in range(10):
        d.until(23.0 + 0.1 * (k + 1))
        d.setpoint(pos=(2.5 + 0.05 * k, -3.0, -2.0), yaw=0.1 * k)
    for k in range(10):
        d.until(24.0 + 0.1 * (k + 1))
        d.setpoint(vel=(0.0, 0.5, 0.0))
    d.until(26.0)                                    # setpoints lost: HOLD
    d.command(R.MAV_CMD_NAV_LAND)
    d.until(31.0)                                    # landed: disarmed
    # a timed trajectory mission flown by each controller
    d.upload(mission_items(Circle(), 4.0, 0.1, 10, 1))
    for c in (0, 1, 2, 3, 4):
        d.param_set("CTRL_TYPE", c, INT32)
        d.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)
        d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        t0 = d.sim.k / 1000.0
        d.until(t0 + 1.0)
        if c == 2:
            d.send(d.mav.mission_set_current_encode(1, 1, 20))
            d.barrier()
        d.until(t0 + 1.5)
        d.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)   # force
        d.until(t0 + 2.5)
    d.command(R.MAV_CMD_MISSION_START)               # not armed
    d.until(d.sim.k / 1000.0 + 0.2)


def run(fc_cmd=None) -> dict:
    import dataclasses
    from sitl.config import load
    cfg = load(os.path.join(ROOT, "configs", "sitl.yaml"))
    cfg = dataclasses.replace(cfg, wind=dataclasses.replace(cfg.wind, window=(2.0, 6.0)))
    d = Driver(fc_cmd or [sys.executable, "-m", "fc"], cfg, seed=3)
    t = time.monotonic()
    try:
        scenario(d)
    finally:
        out = d.close()
    return {"steps": d.n_answers, "answers_sha256": d.answers.hexdigest(),
            "truth_sha256": d.truth.hexdigest(), "gcs": d.trace, "fc_stdout": out,
            "wall_seconds": time.monotonic() - t}


def compare(old: dict, new: dict) -> list:
    """Where two traces differ, in words (empty: equal)."""
    diffs = []
    for k in ("steps", "answers_sha256", "truth_sha256"):
        if old[k] != new[k]:
            diffs.append(f"{k}: {old[k]} != {new[k]}")
    a, b = old["gcs"], new["gcs"]
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            diffs.append(f"GCS message {i}: {json.dumps(x)[:400]} != {json.dumps(y)[:400]}")
            break
    if len(a) != len(b):
        diffs.append(f"GCS messages: {len(a)} != {len(b)}")
    return diffs


if __name__ == "__main__":
    what, path = sys.argv[1], sys.argv[2]
    res = run()
    print(f"{res['steps']} steps, {len(res['gcs'])} GCS messages in {res['wall_seconds']:.1f} s")
    if what == "record":
        keep = {k: v for k, v in res.items() if k not in ("fc_stdout", "wall_seconds")}
        with gzip.open(path, "wt") as f:
            json.dump(keep, f, separators=(",", ":"))
        print(f"wrote {path}")
    else:
        with gzip.open(path, "rt") as f:
            old = json.load(f)
        diffs = compare(old, res)
        print("\n".join(diffs) if diffs else "equal")
        sys.exit(1 if diffs else 0)
