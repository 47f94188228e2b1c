"""`gcs params save|load FILE` and `gcs params upload GAINS.yaml`: the FC's parameters to and from
QGroundControl / MAVProxy files, and a gain file up; gains certified first (gcs.design.certify)."""
from __future__ import annotations

import math
import sys

from fc.signing import SigningError
from gcs.design.certify import before_upload, gain_file, lines, refusal
from gcs.link.client import Client, GcsError
from gcs.link.params_file import ParamFileError, read, write


def _connect(url, log, signing_key=None):
    try:
        c = Client(url, log=log, signing_key=signing_key)
    except SigningError as e:
        raise GcsError(str(e)) from None
    try:
        c.wait_heartbeat(timeout=10.0)
    except GcsError:
        c.close()
        raise
    c.capabilities()
    return c


def _certify_upload(a, current, values) -> bool:
    """Verify before upload (gcs.certify.before_upload); prints the certificate; False if refused."""
    try:
        c = before_upload(current, values, a.alpha, a.eps, only_if_changed=a.action == "load")
    except ValueError as e:
        print(f"gcs params: nothing uploaded: the gains cannot be certified: {e}", file=sys.stderr)
        return False
    if c is None:
        return True                     # the file changes no gain: nothing to certify
    for line in lines(c):
        print(f"gcs params: {line}")
    if c["ok"]:
        return True
    if a.force:
        print(f"gcs params: --force: uploading anyway; {refusal(c)}", file=sys.stderr)
        return True
    print(f"gcs params: nothing uploaded: {refusal(c)}", file=sys.stderr)
    return False


def main(a) -> int:
    for name in ("alpha", "eps"):
        v = getattr(a, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            print(f"gcs params: --{name} must be a finite number > 0, got {v}", file=sys.stderr)
            return 2
    try:
        if a.action == "load":
            values = read(a.file)
        elif a.action == "upload":
            values = gain_file(a.file)
    except (ParamFileError, ValueError) as e:
        print(f"gcs params: {e}", file=sys.stderr)
        return 2
    try:
        c = _connect(a.connect, print, a.signing_key)
    except GcsError as e:
        print(f"gcs params: {e}", file=sys.stderr)
        return 1
    try:
        current = c.fetch_params()
        if a.action == "save":
            write(a.file, current, dict(c.param_types), a.format, *c.target)
            print(f"gcs params: {len(current)} parameters of system {c.target[0]} written to {a.file}")
            return 0
        if not _certify_upload(a, current, {k: v for k, v in values.items() if k in current}):
            return 1
        failed = []
        changed = 0
        for name, v in values.items():
            if name not in current:
                failed.append(f"{name}: the autopilot has no such parameter")
                continue
            try:
                if current[name] != c.set_param(name, v):
                    changed += 1
            except GcsError as e:
                failed.append(str(e))
        print(f"gcs params: {len(values) - len(failed)} of {len(values)} parameters from {a.file} set "
              f"({changed} changed)")
        for f in failed:
            print(f"gcs params: not set: {f}", file=sys.stderr)
        return 1 if failed else 0
    except GcsError as e:
        print(f"gcs params: {e}", file=sys.stderr)
        return 1
    finally:
        c.close()
