"""Mission upload and download for the ground station, per the MAVLink mission protocol.

The client's own link carries them: MISSION_COUNT, then the items the autopilot asks for by
sequence number (MISSION_REQUEST_INT), until its MISSION_ACK; a download asks for each item in
turn and acknowledges the whole list.
"""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from fc.mission_encoding import Item
from gcs.errors import GcsError


def upload(client, items, timeout=3.0, progress=None):
    ts, tc = client.target
    mt = mavlink.MAV_MISSION_TYPE_MISSION
    n = len(items)
    client.conn.mav.mission_count_send(ts, tc, n, mt)
    sent_any = False
    next_report = 0.0
    tries = 0
    while True:
        m = client.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout=timeout)
        if m is None:
            tries += 1
            if tries > 3:
                raise GcsError("mission upload: the autopilot stopped answering")
            if not sent_any:
                client.conn.mav.mission_count_send(ts, tc, n, mt)
            continue
        tries = 0
        if m.get_type() == "MISSION_ACK":
            if m.type != mavlink.MAV_MISSION_ACCEPTED:
                name = mavlink.enums["MAV_MISSION_RESULT"][m.type].name
                why = f" ({client.texts[-1]})" if client.texts else ""
                raise GcsError(f"mission upload refused: {name}{why}")
            return n
        if not 0 <= m.seq < n:
            continue
        sent_any = True
        it = items[m.seq]
        client.conn.mav.send(it.to_msg(client.conn.mav, ts, tc))
        if progress and m.seq / n >= next_report:
            progress(m.seq, n)
            next_report += 0.25

def download(client, timeout=2.0):
    ts, tc = client.target
    mt = mavlink.MAV_MISSION_TYPE_MISSION
    client.conn.mav.mission_request_list_send(ts, tc, mt)
    m = client.recv(["MISSION_COUNT"], timeout=timeout)
    if m is None:
        raise GcsError("mission download: no MISSION_COUNT")
    items = []
    for seq in range(m.count):
        for _ in range(5):
            client.conn.mav.mission_request_int_send(ts, tc, seq, mt)
            it = client.recv(["MISSION_ITEM_INT"], timeout=timeout, cond=lambda x: x.seq == seq)
            if it is not None:
                items.append(Item.from_msg(it))
                break
        else:
            raise GcsError(f"mission download: item {seq} never came")
    client.conn.mav.mission_ack_send(ts, tc, mavlink.MAV_MISSION_ACCEPTED, mt)
    return items

