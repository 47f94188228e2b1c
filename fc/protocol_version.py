"""PROTOCOL_VERSION (id 300), which pymavlink's common dialect does not carry.

MAVLink 2 handshake message (minimal.xml): QGroundControl asks for it with
MAV_CMD_REQUEST_PROTOCOL_VERSION and falls back to MAVLink 1 if it never comes. Defined here the
way pymavlink defines its messages, and registered so that pymavlink parsers decode it too.
"""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink

MSG_ID = 300
CRC_EXTRA = 217


class MAVLink_protocol_version_message(mavlink.MAVLink_message):
    id = MSG_ID
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = CRC_EXTRA
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version, min_version, max_version, spec_version_hash, library_version_hash):
        mavlink.MAVLink_message.__init__(self, MSG_ID, "PROTOCOL_VERSION")
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav, force_mavlink1=False):
        return self._pack(mav, CRC_EXTRA, self.unpacker.pack(
            self.version, self.min_version, self.max_version, *self.spec_version_hash,
            *self.library_version_hash), force_mavlink1=force_mavlink1)


mavlink.mavlink_map.setdefault(MSG_ID, MAVLink_protocol_version_message)


def message(version=200, min_version=100, max_version=200):
    return MAVLink_protocol_version_message(version, min_version, max_version, [0] * 8, [0] * 8)
