"""Fast paths give the same numbers as the full ones (issue 14): the scipy-free PCHIP of
the tabulated co-flow map against scipy's PchipInterpolator, bit for bit."""

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from ftv.core.propulsion.coflow import TabulatedCoflowMap, pchip_coefficients
from ftv.core.vehicle import load_vehicle


@pytest.mark.parametrize("seed", range(6))
def test_pchip_coefficients_equal_scipys(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    x = np.cumsum(rng.uniform(0.01, 1.0, n))
    y = rng.normal(size=n) if seed % 2 else np.cumsum(rng.uniform(0.0, 1.0, n))
    if seed == 4:
        y[3:6] = y[3]  # flat run: zero slopes
    assert np.array_equal(pchip_coefficients(x, y), PchipInterpolator(x, y).c)


def test_tabulated_map_uses_scipys_pchip():
    """The map's cell coefficients are scipy's (so its angles and thrust ratios are the
    ones it gave with scipy), and its angles agree with scipy's evaluation to round-off."""
    m = TabulatedCoflowMap.from_vehicle(load_vehicle())
    ref = PchipInterpolator(m._r, m._d, extrapolate=False)
    assert np.array_equal(np.array(m._cd).T, ref.c)
    r = np.linspace(m.r_dead, m.r_max, 97)[1:-1]
    assert np.allclose([m.angle(float(v)) for v in r], ref(r), rtol=1e-14, atol=1e-16)


def test_recorder_rows_equal_direct_reads_bit_for_bit(ssp_default):
    """simulate() records the connected outputs from the values the propagation read; the
    rows equal those of one fmi2GetReal of every output per FMU and step, bit for bit."""
    import math

    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    with CoSimSystem(ssp_default) as s:
        res = api.trim_phase(s, "cruise", V=80.0)
        x0 = list(res.state)
        x0[0] += 3.0
        x0[4] += math.radians(2.0)
        runs = []
        for direct in (False, True):
            if direct:
                s.recorder = s.vr_getter  # the per-FMU read of every recorded output
            api.plant_for(s).evaluate(x0, res.controls)
            out = s.simulate(s.time + 1.0, 0.01, progress=False, initialized=True)
            runs.append(out)
    a, b = runs
    assert a["names"] == b["names"] and len(a["names"]) > 40
    assert len(a["rows"]) == 101
    assert a["rows"] == b["rows"]
    assert a["rows"][-1] != a["rows"][0]
