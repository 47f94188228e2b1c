"""The FC's telemetry: the CTRL array layout (light enough for log readers to import), and a
lean packer for the streamed messages.

DEBUG_FLOAT_ARRAY "CTRL" (array_id CTRL_ARRAY_ID) carries, at the telemetry rate, the fields
below in this order (the rest of its 58 floats are zero).

`Packer` frames a message from the arguments of pymavlink's `<name>_encode` in their order,
with struct and the link's own sequence counter: the same bytes as pymavlink's (tested), at a
tenth of the cost. The FC packs its periodic streams this way and sends the frames that fall
due on one step in one datagram.
"""
import struct

from .limits import saturate_field

CTRL_FIELDS = ("t_mission", "u_z", "tau_phi", "tau_theta", "tau_psi",
               "sigma_z", "sigma_phi", "sigma_theta", "sigma_psi",
               "r_phi", "r_theta", "r_psi", "e_x", "e_y", "e_z", "phi", "theta", "psi",
               "energy", "ctrl", "u_zz", "phi_cmd", "theta_cmd",
               "r_x", "r_y", "r_z", "p_x", "p_y", "p_z",
               "nu_z", "nu_phi", "nu_theta", "nu_psi", "t_end")
# nu_*: the laws' auxiliary outputs (the ASMC's adaptive gains; NaN for the others); t_end: the
# active reference's own length in s (a timed mission's last waypoint, a path's legs; 0 for a
# hold or offboard setpoints), so that a log says where its mission ends
CTRL_ARRAY_ID = 1


class Packer:
    """Lean MAVLink 2 framing for the messages named, sharing `mav`'s ids and sequence."""

    def __init__(self, mav, names):
        from pymavlink.dialects.v20 import common as mavlink
        self.mav = mav
        self.specs = {}
        for name in names:
            cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
            order = [cls.fieldnames.index(f) for f in cls.ordered_fieldnames]
            arrays = {cls.fieldnames.index(f): n for f, n, t in
                      zip(cls.ordered_fieldnames, cls.array_lengths,
                          [cls.fieldtypes[cls.fieldnames.index(f)] for f in cls.ordered_fieldnames])
                      if n and t != "char"}
            types = [cls.fieldtypes[i] for i in order]
            self.specs[name] = (cls.id, cls.crc_extra, struct.Struct(cls.unpacker.format).pack,
                                order, arrays, types)
        self.saturated = 0        # frames whose values had to be limited to their fields' types

    def frame(self, name: str, *args) -> bytes:
        """The frame pymavlink's mav.<name>_encode(*args) would send."""
        from .common.hilcodec import frame
        msgid, crc_extra, pack, order, arrays, types = self.specs[name]
        vals = []
        for i in order:
            if i in arrays:
                vals.extend(args[i])
            else:
                vals.append(args[i])
        try:
            payload = pack(*vals)
        except (struct.error, OverflowError, TypeError, ValueError):
            # a value its field cannot carry: limited as a C cast would (fc.limits), counted
            self.saturated += 1
            vals = []
            for i, t in zip(order, types):
                v = saturate_field(t, args[i])
                if i in arrays:
                    vals.extend(v)
                else:
                    vals.append(v)
            payload = pack(*vals)
        mav = self.mav
        buf = frame(mav.seq, mav.srcSystem, mav.srcComponent, msgid, crc_extra, payload)
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(buf)
        return buf
