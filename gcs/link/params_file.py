"""Parameter files that QGroundControl and MAVProxy load and save.

QGroundControl: "# ..." comments, then one line per parameter, tab separated:
    <vehicle id> <component id> <name> <value> <MAV_PARAM_TYPE>
MAVProxy: "<name> <value>" per line (spaces or commas), "#" comments.
`read` accepts either (line by line); `write` writes either.
"""
from __future__ import annotations

import math

from fc.common.files import FileError, read_regular, write_atomic
from fc.param_table import BY_NAME, PARAMS

MAX_BYTES = 1 << 20         # a parameter file is a few kB


class ParamFileError(ValueError):
    pass


def write(path: str, values: dict, types: dict | None = None, fmt: str = "qgc", sysid=1, compid=1):
    types = types or {}
    out = []
    if fmt == "qgc":
        out.append(f"# Onboard parameters for Vehicle {sysid}\n#\n"
                   "# Vehicle-Id Component-Id Name Value Type\n")
    for name, v in values.items():
        t = types.get(name, 6 if isinstance(v, int) else 9)
        val = f"{int(v)}" if t in (1, 2, 3, 4, 5, 6, 7, 8) else f"{float(v):.9g}"
        out.append(f"{sysid}\t{compid}\t{name}\t{val}\t{t}\n" if fmt == "qgc" else f"{name:<16} {val}\n")
    write_atomic(path, "".join(out).encode())


def read(path: str) -> dict:
    """-> {name: number}; ParamFileError naming the first bad line."""
    try:
        lines = read_regular(path, MAX_BYTES, "parameter file").decode("utf-8").splitlines()
    except FileError as e:
        raise ParamFileError(str(e)) from None
    except OSError as e:
        raise ParamFileError(f"cannot read {path}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise ParamFileError(f"{path}: not a parameter file (not text)") from None
    out = {}
    for n, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split() if "\t" not in line else line.split("\t")
        parts = [p.strip() for p in parts if p.strip()]
        if len(parts) >= 5:
            name, val = parts[2], parts[3]
        elif len(parts) >= 2:
            name, val = parts[0], parts[1]
        else:
            raise ParamFileError(f"{path}:{n}: expected 'NAME VALUE' or a QGroundControl line")
        try:
            num = float(val)
        except ValueError:
            raise ParamFileError(f"{path}:{n}: {name}: {val!r} is not a number") from None
        if not math.isfinite(num):
            raise ParamFileError(f"{path}:{n}: {name}: {val!r} is not a finite number")
        out[name] = int(num) if num == int(num) and "." not in val and "e" not in val.lower() else num
    return out


def write_fc_params(path, values: dict, sysid=1, compid=1):
    """The FC's parameters as a QGroundControl / MAVProxy-loadable file (tab separated, with each
    parameter's declared type)."""
    types = {n: PARAMS[BY_NAME[n]].type for n in values if n in BY_NAME}
    write(path, values, types, "qgc", sysid, compid)
