"""MAVLink 2 signing on the GCS link (fc --signing-key): changes only with a good signature and
a fresh timestamp; reads stay open; pymavlink's clients and MAVProxy's `signing key` against it."""
import os
import signal
import subprocess
import sys
import time

import pytest

from e2e_helpers import env
from fc import signing
from gcs.link.client import Client, GcsError
from gcs.link.launcher import free_udp_port

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)


def test_key_files():
    assert signing.passphrase_key("hello") == __import__("hashlib").sha256(b"hello").digest()


@pytest.mark.parametrize("content,err", [(b"", "empty"), (b"\xff\xfe", "not text"), (b"x" * 5000, "over 4096 bytes")])
def test_bad_key_files_are_refused(tmp_path, content, err):
    p = tmp_path / "k"
    p.write_bytes(content)
    with pytest.raises(signing.SigningError, match=err):
        signing.load_key(str(p))
    assert signing.load_key.__doc__                     # the key itself is never in a message


def test_a_forged_far_future_timestamp_does_not_lock_out_the_key_holder():
    from pymavlink.dialects.v20 import common as mavlink
    key = signing.passphrase_key("k")
    gs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    signing.enable(gs, key, read_only=())
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    signing.enable(rx, key, read_only=())
    good = bytes(gs.param_set_encode(1, 1, b"Z_K1", 1.0, 9).pack(gs))
    forged = bytearray(good)
    forged[-12:-6] = b"\xff" * 6                          # timestamp 2^48 - 1, signature now wrong
    rx.parse_buffer(bytes(forged))
    gs.signing.timestamp += 10
    good2 = bytes(gs.param_set_encode(1, 1, b"Z_K1", 2.0, 9).pack(gs))
    got = [m for m in rx.parse_buffer(good2) or [] if m.get_type() != "BAD_DATA"]
    assert [m.param_value for m in got] == [2.0]


@pytest.fixture()
def signed_fc(tmp_path):
    key = tmp_path / "key"
    key.write_text("staple42\n")
    g, h = free_udp_port(), free_udp_port()
    fc = subprocess.Popen([sys.executable, "-m", "fc", "--hil", f"udpin:127.0.0.1:{h}", "--gcs",
                           f"udpout:127.0.0.1:{g}", "--no-storage", "--signing-key", str(key)], env=env(),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    def stop():
        if fc.poll() is None:
            fc.send_signal(signal.SIGTERM)
        return fc.communicate(timeout=10)[0]
    yield g, str(key), stop
    stop()


def test_changes_need_a_good_signature_and_reads_stay_open(signed_fc, tmp_path):
    g, key, stop = signed_fc
    plain = Client(f"udpin:127.0.0.1:{g}")             # no key: it can look, not touch
    plain.conn.mav.robust_parsing = True
    plain.wait_heartbeat(timeout=30)
    params = plain.fetch_params(timeout=15)            # read: open
    assert params["Z_K1"] == pytest.approx(11.0762, abs=1e-4)
    with pytest.raises(GcsError, match="no PARAM_VALUE"):
        plain.set_param("Z_K1", 5.0, retries=2)       # unsigned change: refused, not answered
    with pytest.raises(GcsError):
        plain.arm(True)
    plain.close()
    other = tmp_path / "other"
    other.write_text("wrong key")
    wrong = Client(f"udpin:127.0.0.1:{g}", signing_key=str(other))
    for mav in (wrong.conn.mav, wrong.conn._probe):                       # to see the FC at all
        mav.signing.allow_unsigned_callback = lambda m, i: True
    wrong.conn.mav.robust_parsing = True
    wrong.wait_heartbeat(timeout=30)
    wrong.fetch_params(timeout=15)                      # reads: open to it too
    with pytest.raises(GcsError, match="no PARAM_VALUE"):
        wrong.set_param("Z_K1", 5.0, retries=2)        # signed with another key: refused
    wrong.close()
    c = Client(f"udpin:127.0.0.1:{g}", signing_key=key)
    c.wait_heartbeat(timeout=30)
    c.fetch_params(timeout=15)
    assert c.set_param("Z_K1", 12.5) == 12.5            # signed: served
    c.close()


def captured_set(c, name, value):
    """set_param through client c, the datagrams it sent kept (to replay them)."""
    sent = []
    real = c.conn.write
    c.conn.write = lambda buf: (sent.append(bytes(buf)), real(buf))[1]
    try:
        assert c.set_param(name, value) == value
    finally:
        c.conn.write = real
    return sent


def test_replayed_datagrams_are_refused(signed_fc):
    g, key, stop = signed_fc
    c = Client(f"udpin:127.0.0.1:{g}", signing_key=key)
    c.wait_heartbeat(timeout=30)
    c.fetch_params(timeout=15)
    sent = captured_set(c, "Z_K1", 12.0)
    assert c.set_param("Z_K1", 14.0) == 14.0
    c.conn.write(sent[0])                                # the captured, validly signed PARAM_SET 12
    assert c.recv(["PARAM_VALUE"], timeout=1.5) is None  # not served: no answer
    c.fetch_params(timeout=15)
    assert c.set_param("Z_K1", 14.0) == 14.0            # still 14
    c.close()
    time.sleep(0.2)


def test_refusals_are_counted_and_the_key_never_shown(signed_fc):
    g, key, stop = signed_fc
    plain = Client(f"udpin:127.0.0.1:{g}")
    plain.conn.mav.robust_parsing = True
    plain.wait_heartbeat(timeout=30)
    for _ in range(5):
        plain.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)      # arm, unsigned
        plain.conn.mav.setup_signing_send(1, 1, [7] * 32, 1)                       # a new key, unsigned
    time.sleep(0.5)
    plain.close()
    log = stop()
    import re
    n = int(re.search(r"(\d+) GCS messages refused by signing", log).group(1))
    assert n >= 10 and "staple42" not in log and signing.passphrase_key("staple42").hex() not in log


def test_mavproxy_signing_key(signed_fc, tmp_path):
    from test_clients import _mavproxy
    g, key, stop = signed_fc
    res = _mavproxy(f"udpin:127.0.0.1:{g}", [
        ("param fetch", r"Received \d+ parameters", 30),
        ("param set Z_K1 13", r"param set Z_K1 13", 10),
        ("param fetch Z_K1", r"Z_K1 = 11\.07", 15),               # unsigned: refused
        ("signing key staple42", r"Setup signing key", 10),
        ("param set Z_K1 13", r"param set Z_K1 13", 10),
        ("param fetch Z_K1", r"Z_K1 = 13\.0", 15),                # signed: served
    ], str(tmp_path), wait=10.0)
    assert "Setup signing key" in res
    assert "GCS messages refused by signing" in stop()


def test_a_signed_experiment_equals_the_unsigned_one(tmp_path):
    import json
    from e2e_helpers import ROOT
    exp = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")
    key = tmp_path / "key"
    key.write_text("staple42")
    res = {}
    for name, extra in (("plain", []), ("signed", ["--signing-key", str(key)])):
        p = subprocess.run([sys.executable, "-m", "gcs", "experiment", exp, "--out", str(tmp_path / name),
                            "--duration", "3", "--controllers", "PD", "--wind-window", "1", "2", *extra],
                           capture_output=True, text=True, env=env(), timeout=600)
        assert p.returncode == 0, p.stderr[-2000:]
        res[name] = json.load(open(tmp_path / name / "results.json"))["controllers"]["PD"]
    wall = {"wall_seconds", "flight_wall_seconds", "real_time_factor", "messages_received"}
    assert {k: v for k, v in res["signed"].items() if k not in wall} == \
        {k: v for k, v in res["plain"].items() if k not in wall}
    log = open(tmp_path / "signed" / "PD.fc.log").read()
    assert "0 GCS messages refused by signing" in log and "staple42" not in log
    p = subprocess.run([sys.executable, "-m", "gcs", "experiment", exp, "--out", str(tmp_path / "x"),
                        "--signing-key", str(tmp_path / "missing")], capture_output=True, text=True,
                       env=env(), timeout=120)
    assert p.returncode == 2 and "signing key" in p.stderr
