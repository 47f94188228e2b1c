"""The FC's side of the MAVLink mission protocol (pure: it takes messages and the wall time, and
returns the messages to send): upload (MISSION_COUNT, then MISSION_REQUEST_INT for each item,
MISSION_ACK), download (MISSION_REQUEST_LIST, MISSION_COUNT, items on request), clear
(MISSION_CLEAR_ALL). Items are re-requested after 1.5 s without an answer, at most 5 times; a
failed or cancelled upload keeps the previous mission. A mission is checked (fc/mission_encoding.py)
before it replaces the old one."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from ..mission_encoding import CMD_TRAJ_TIMING, MAX_ITEMS, Item, MissionInvalid, trajectory_from_items, validate_plain

TIMEOUT = 1.5
RETRIES = 5


class MissionServer:
    """FC side of the mission protocol (pure). handle(msg, now) / tick(now) -> list of messages."""

    def __init__(self, mav, on_new_mission, can_change=lambda: (True, ""), home=lambda: (0.0, 0.0, 0.0)):
        self.mav = mav
        self.items: list[Item] = []
        self.on_new_mission = on_new_mission   # called with (items, trajectory, t_first, dt)
        self.can_change = can_change           # -> (ok, reason)
        self.home = home
        self.up = None      # upload in progress: dict
        self.text = []      # STATUSTEXT lines to send

    def _ack(self, m_or_peer, code, mtype=mavlink.MAV_MISSION_TYPE_MISSION):
        ts, tc = m_or_peer
        return self.mav.mission_ack_encode(ts, tc, code, mtype)

    def handle(self, m, now: float):
        t = m.get_type()
        peer = (m.get_srcSystem(), m.get_srcComponent())
        mtype = getattr(m, "mission_type", 0)
        if t in ("MISSION_COUNT", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL") and \
                mtype != mavlink.MAV_MISSION_TYPE_MISSION:
            if t == "MISSION_REQUEST_LIST":   # no fence or rally points: an empty list
                return [self.mav.mission_count_encode(peer[0], peer[1], 0, mtype)]
            return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        if t == "MISSION_COUNT":
            ok, why = self.can_change()
            if not ok:
                self.text.append(f"Mission upload refused: {why}")
                return [self._ack(peer, mavlink.MAV_MISSION_DENIED)]
            if m.count > MAX_ITEMS:
                return [self._ack(peer, mavlink.MAV_MISSION_NO_SPACE)]
            if m.count == 0:
                return self._finish_upload(peer, [])
            self.up = {"peer": peer, "count": m.count, "items": [], "last": now, "tries": 0}
            return [self._request(0)]
        if t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self.up
            if up is None or peer != up["peer"]:
                return []
            if mtype != mavlink.MAV_MISSION_TYPE_MISSION:
                return []
            nxt = len(up["items"])
            if m.seq != nxt:
                return [self._request(nxt)] if m.seq < nxt else []
            try:
                up["items"].append(Item.from_msg(m))
            except MissionInvalid as e:         # answered, the upload ended, the old mission kept
                self.up = None
                self.text.append(f"Mission rejected: {e}; previous mission kept")
                return [self._ack(peer, e.code)]
            up["last"], up["tries"] = now, 0
            if len(up["items"]) == up["count"]:
                items = up["items"]
                self.up = None
                return self._finish_upload(peer, items)
            return [self._request(nxt + 1)]
        if t == "MISSION_REQUEST_LIST":
            return [self.mav.mission_count_encode(peer[0], peer[1], len(self.items),
                                                  mavlink.MAV_MISSION_TYPE_MISSION)]
        if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if mtype != mavlink.MAV_MISSION_TYPE_MISSION:
                return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
            if not 0 <= m.seq < len(self.items):
                return [self._ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE)]
            return [self.items[m.seq].to_msg(self.mav, *peer)]
        if t == "MISSION_CLEAR_ALL":
            ok, why = self.can_change()
            if not ok:
                self.text.append(f"Mission clear refused: {why}")
                return [self._ack(peer, mavlink.MAV_MISSION_DENIED)]
            self.items = []
            self.on_new_mission([], None, 0.0, 0.0)
            return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)]
        if t == "MISSION_ACK":
            if self.up is not None and peer == self.up["peer"]:   # the GCS cancelled its upload
                self.up = None
                self.text.append("Mission upload cancelled by the ground station; previous mission kept")
            return []
        return []

    def _request(self, seq):
        ts, tc = self.up["peer"]
        return self.mav.mission_request_int_encode(ts, tc, seq, mavlink.MAV_MISSION_TYPE_MISSION)

    def _finish_upload(self, peer, items):
        if not items:
            self.items = []
            self.on_new_mission([], None, 0.0, 0.0)
            return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)]
        try:
            if items[0].command == CMD_TRAJ_TIMING:
                traj, tfirst, dt = trajectory_from_items(items)
                what = f"{len(items) - 1} timed waypoints, {traj.duration:.1f} s"
            else:
                warns = validate_plain(items, self.home())
                traj, tfirst, dt = None, 0.0, 0.0
                self.text += warns
                what = f"{len(items)} items (waypoints at cruise speed)"
        except MissionInvalid as e:
            self.text.append(f"Mission rejected: {e}; previous mission kept")
            return [self._ack(peer, e.code)]
        except Exception as e:  # noqa: BLE001 - an unforeseen item must still get an answer
            self.text.append(f"Mission rejected ({type(e).__name__}: {e}); previous mission kept")
            return [self._ack(peer, mavlink.MAV_MISSION_ERROR)]
        self.items = items
        self.on_new_mission(items, traj, tfirst, dt)
        self.text.append(f"Mission accepted: {what}")
        return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED)]

    def tick(self, now: float):
        up = self.up
        if up is None or now - up["last"] < TIMEOUT:
            return []
        if up["tries"] >= RETRIES:
            peer = up["peer"]
            self.up = None
            self.text.append("Mission upload timed out; previous mission kept")
            return [self._ack(peer, mavlink.MAV_MISSION_OPERATION_CANCELLED)]
        up["tries"] += 1
        up["last"] = now
        return [self._request(len(up["items"]))]
