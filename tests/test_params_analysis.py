import math
import struct

import numpy as np
import pytest

from fc.param_table import INT32, PARAMS, ParamError, ParamStore, f32
from gcs.analysis.indices import energy, indices


def test_defaults_are_table2():
    p = ParamStore()
    g = p.gains()
    assert (g["Z_K1"], g["Z_K2"]) == (f32(11.0762), f32(7.9104))
    assert (g["X_K1"], g["X_K2"], g["Y_K1"], g["Y_K2"]) == (2.0, f32(2.4), 2.0, 5.0)
    assert [g[f"{s}_RHO"] for s in ("Z", "PHI", "THE", "PSI")] == [30.0, 40.0, 40.0, 40.0]
    assert [g[f"{s}_R"] for s in ("Z", "PHI", "THE", "PSI")] == [2.0, 1.0, 1.0, 2.0]
    assert all(g[f"{s}_G{i}"] == f32(0.1) for s in ("Z", "PHI", "THE", "PSI") for i in (1, 2))


def test_names_and_metadata():
    names = [p.name for p in PARAMS]
    assert len(names) == len(set(names))
    for p in PARAMS:
        assert len(p.name) <= 16 and p.min <= p.default <= p.max and p.desc


def test_set_validates_and_rounds_to_float32():
    p = ParamStore()
    assert p.set("Z_K1", 11.0762) == f32(11.0762)
    with pytest.raises(ParamError, match="outside"):
        p.set("CTRL_TYPE", 7)
    with pytest.raises(ParamError, match="integer"):
        p.set("CTRL_TYPE", 1.5)
    with pytest.raises(ParamError, match="finite"):
        p.set("Z_K1", float("nan"))
    with pytest.raises(ParamError, match="unknown"):
        p.set("NOPE", 1)


def test_int_encoding_is_bytewise():
    p = PARAMS[0]
    assert p.type == INT32
    wire = ParamStore.encode(p, 2)
    assert struct.unpack("<i", struct.pack("<f", wire))[0] == 2
    assert ParamStore.decode(p, wire, INT32) == 2


def test_indices_known_answers():
    T, c = 10.0, 0.5
    t = np.linspace(0, T, 10001)
    e = np.full((len(t), 3), c / math.sqrt(3))
    r = indices(t, e)
    assert r["IAE"] == pytest.approx(c * T)
    assert r["ISE"] == pytest.approx(c * c * T)
    assert r["ITAE"] == pytest.approx(c * T * T / 2)
    assert r["ITSE"] == pytest.approx(c * c * T * T / 2)
    r = indices(t, np.exp(-t))
    assert r["IAE"] == pytest.approx(1 - math.exp(-T), rel=1e-6)
    assert r["ITAE"] == pytest.approx(1 - (T + 1) * math.exp(-T), rel=1e-6)


def test_energy_hover_floor():
    t = np.linspace(0, 500, 50001)
    u = np.zeros((len(t), 4))
    u[:, 0] = 1.6 * 9.8
    assert energy(t, u) == pytest.approx(1.229e5, rel=1e-3)
