"""Thin UDP endpoints named by pymavlink connection strings (the I/O edge of both links).

    udpin:HOST:PORT    bind HOST:PORT; the peer is learnt from the first valid message
                       (`accept`) and kept while it talks: datagrams from anyone else are dropped
                       and counted; after `relock` s of silence another sender may take its place
                       (the owner may set relock to inf: never); with `peer` given, only that
                       address is ever heard
    udpout:HOST:PORT   send to HOST:PORT from an ephemeral port (or `local_port`); only datagrams
                       from HOST:PORT are received, the rest dropped and counted

Sockets are bound exclusively (no SO_REUSEADDR): no other local process can bind the same port
and read what is sent to it.

Each datagram is parsed on its own (MAVLink over UDP: a datagram is a unit), so a broken or
truncated frame never swallows the next; MAVLink 1 frames are refused and counted; of one
datagram, a message repeated is served once and at most MAX_PER_DATAGRAM are served, the rest
counted and dropped.
"""
from __future__ import annotations

import os
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from .hil import make_mav

_yield = getattr(os, "sched_yield", lambda: None)
MAX_PER_DATAGRAM = 16     # messages served from one datagram (a client sends one or a few)
MAX_PER_READ = 256        # datagrams taken from the socket per read (the rest wait for the next)


def parse_datagram(mav, data: bytes):
    """pymavlink's parser on one datagram alone (its state reset first: over UDP a datagram is
    a unit, so a frame cut short at its end must not swallow the next datagram's start).
    Returns (messages, truncated)."""
    mav.buf, mav.buf_index, mav.have_prefix_error = bytearray(), 0, False
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
    msgs = mav.parse_buffer(data) or []
    return msgs, len(mav.buf) > mav.buf_index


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

    def __init__(self, url: str, sysid: int, compid: int, rcvbuf: int = 1 << 21, relock: float = 3.0,
                 peer: tuple | None = None, local_port: int = 0):
        self.url = url
        self.kind, host, port = parse_endpoint(url)
        try:
            host = socket.gethostbyname(host)
        except OSError:
            raise ValueError(f"bad endpoint {url!r}: unknown host {host!r}") from None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        except OSError:
            pass
        try:
            if self.kind == "udpin":
                self.sock.bind((host, port))
                self.peer = None
            else:
                self.sock.bind(("0.0.0.0" if host != "127.0.0.1" else "127.0.0.1", local_port))
                self.peer = (host, port)
        except OSError as e:
            self.sock.close()
            where = port if self.kind == "udpin" else local_port
            why = "is in use by another process" if e.errno == 98 else f"cannot be bound: {e.strerror}"
            raise OSError(e.errno, f"{url}: UDP port {where} {why}") from None
        self.fixed = False            # udpin given its peer: nobody else is ever heard
        if peer is not None and self.kind == "udpin":
            self.peer, self.fixed = (socket.gethostbyname(peer[0]), int(peer[1])), True
        self.sock.setblocking(False)
        self.mav, self.sink = make_mav(sysid, compid)
        self.bad_packets = 0          # datagrams or frames that did not parse
        self.foreign = 0              # datagrams from someone other than the peer
        self.mavlink1 = 0             # MAVLink 1 frames refused
        self.excess = 0               # messages beyond MAX_PER_DATAGRAM in one datagram, dropped
        self.relock = relock
        self.addrs = []               # udpin while open to a new peer: the senders of recv_raw's datagrams
        self._last_peer = -1e9        # when the peer last sent
        self._chosen = False          # a new peer was accepted from the datagrams of this read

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
        """All datagrams waiting now from the peer (non-blocking), unparsed, at most MAX_PER_READ.
        udpin without a peer yet (or whose peer fell silent for `relock` s): every datagram, with
        its sender in self.addrs, for the caller to `accept` the one that carried a valid message."""
        out = []
        addrs = self.addrs = []
        peer = self.peer
        udpin = self.kind == "udpin"
        now = time.monotonic() if udpin else 0.0     # udpout never changes its peer: no clock
        open_ = udpin and not self.fixed and (peer is None or now - self._last_peer > self.relock)
        self._chosen = False
        heard = False
        for _ in range(MAX_PER_READ):          # bounded work per read: a flood waits, and the
            try:                                # kernel drops what its buffer cannot hold
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue
            if addr == peer:
                heard = True
            elif not open_:
                self.foreign += 1
                continue
            out.append(data)
            if open_:
                addrs.append(addr)
        if heard and udpin:
            self._last_peer = now
        return out

    def from_peer(self, i: int) -> bool:
        """The i-th datagram of the last recv_raw came from the peer (always, unless the link was
        open to a new one)."""
        return not self.addrs or self.addrs[i] == self.peer

    def accept(self, i: int) -> bool:
        """The i-th datagram of the last recv_raw carried a valid message: its sender becomes the
        peer, unless another newcomer was accepted from the same read (then False: drop it)."""
        if self.kind != "udpin" or i >= len(self.addrs):
            return True
        addr = self.addrs[i]
        if addr != self.peer:
            if self._chosen:
                self.foreign += 1
                return False
            self.peer, self._chosen = addr, True
        self._last_peer = time.monotonic()
        return True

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
        """pymavlink messages in one datagram, parsed on its own; bad frames, MAVLink 1 frames
        and a truncated tail are counted and dropped."""
        try:
            msgs, truncated = parse_datagram(self.mav, data)
        except Exception:
            self.bad_packets += 1
            return []
        if truncated:                           # a frame cut short by the datagram's end
            self.bad_packets += 1
        out = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad_packets += 1
            elif m.get_msgbuf()[0] != mavlink.PROTOCOL_MARKER_V2:
                self.mavlink1 += 1
            else:
                out.append(m)
        return out

    def _bounded(self, msgs):
        """One datagram's messages, each distinct one once (a request repeated 5000 times in
        one datagram is one request), at most MAX_PER_DATAGRAM of them."""
        seen, out = set(), []
        for m in msgs:
            key = (m.get_msgId(), bytes(m.get_payload() or b""))
            if key in seen:
                self.excess += 1
                continue
            seen.add(key)
            if len(out) == MAX_PER_DATAGRAM:
                self.excess += 1
                continue
            out.append(m)
        return out

    def recv(self):
        """All messages waiting now from the peer (non-blocking); bad datagrams are counted and
        dropped; udpin learns its peer from the first datagram that carries a message."""
        out = []
        for i, d in enumerate(self.recv_raw()):
            if not self.from_peer(i) and self._chosen:
                self.foreign += 1
                continue
            msgs = self.parse(d)
            if msgs:
                if not self.from_peer(i) and not self.accept(i):
                    continue
                if len(msgs) > 1:                     # bounded work per datagram
                    msgs = self._bounded(msgs)
                out += msgs
        return out

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass


__all__ = ["UdpLink", "parse_endpoint", "mavlink"]
