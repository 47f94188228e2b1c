"""Thin UDP endpoints named by pymavlink connection strings (the I/O edge of both links).

    udpin:HOST:PORT    bind HOST:PORT and answer whoever sent the last datagram
    udpout:HOST:PORT   send to HOST:PORT from an ephemeral port, receive the answers there
"""
from __future__ import annotations

import os
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from .hil import make_mav

_yield = getattr(os, "sched_yield", lambda: None)


def parse_endpoint(url: str):
    """'udpin:127.0.0.1:4560' -> ('udpin', '127.0.0.1', 4560); clear ValueError otherwise."""
    parts = str(url).split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout", "udp"):
        raise ValueError(f"bad endpoint {url!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    kind = "udpin" if parts[0] == "udp" else parts[0]
    try:
        port = int(parts[2])
    except ValueError:
        raise ValueError(f"bad endpoint {url!r}: port {parts[2]!r} is not a number") from None
    if not 0 <= port <= 65535 or (kind == "udpout" and port == 0):
        raise ValueError(f"bad endpoint {url!r}: port out of range")
    return kind, parts[1] or "0.0.0.0", port


class UdpLink:
    """A MAVLink 2 endpoint over one UDP socket."""

    def __init__(self, url: str, sysid: int, compid: int, rcvbuf: int = 1 << 21):
        self.url = url
        self.kind, host, port = parse_endpoint(url)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        except OSError:
            pass
        if self.kind == "udpin":
            self.sock.bind((host, port))
            self.peer = None
        else:
            self.sock.bind(("0.0.0.0" if host not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
            self.peer = (host, port)
        self.sock.setblocking(False)
        self.mav, self.sink = make_mav(sysid, compid)
        self.bad_packets = 0

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self):
        return self.sock.fileno()

    def send_bytes(self, buf: bytes) -> bool:
        if self.peer is None:
            return False
        try:
            self.sock.sendto(buf, self.peer)
            return True
        except (BlockingIOError, ConnectionRefusedError, OSError):
            return False

    def send(self, msg) -> bool:
        """Pack a pymavlink message with this endpoint's ids and sequence, and send it."""
        self.mav.send(msg)
        return self.send_bytes(self.sink.buf)

    def recv_raw(self):
        """All datagrams waiting now (non-blocking), unparsed; remembers the sender (udpin)."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                continue
            if self.kind == "udpin":
                self.peer = addr
            out.append(data)

    def poll(self, spin: float):
        """Datagrams waiting now, or arriving within `spin` seconds of polling (the lockstep's
        answer comes within ~50 us: polling saves a blocking wait's wake-up latency). Between
        polls the CPU is offered to any other runnable process (sched_yield), so that two
        lockstep pairs on two cores do not starve each other. [] if nothing came."""
        data = self.recv_raw()
        if data or spin <= 0:
            return data
        end = time.perf_counter() + spin
        while True:
            _yield()
            data = self.recv_raw()
            if data or time.perf_counter() >= end:
                return data

    def parse(self, data: bytes):
        """pymavlink messages in one datagram; bad ones are counted and dropped."""
        try:
            msgs = self.mav.parse_buffer(data)
        except Exception:
            self.bad_packets += 1
            return []
        out = []
        for m in msgs or ():
            if m.get_type() == "BAD_DATA":
                self.bad_packets += 1
            else:
                out.append(m)
        return out

    def recv(self):
        """All messages waiting now (non-blocking); bad datagrams are counted and dropped."""
        return [m for d in self.recv_raw() for m in self.parse(d)]

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass


__all__ = ["UdpLink", "parse_endpoint", "mavlink"]
