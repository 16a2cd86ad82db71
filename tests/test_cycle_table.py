"""The fast path of the engine cycle (build-time tables + Newton on the closed-form
matching residual) against the full cycle (the matching solved by a root finder), and the
cache: what is stored and loaded gives the same numbers as the tables built in-process."""

import math

import numpy as np
import pytest

from ftv.core.environment.atmosphere import isa
from ftv.core.propulsion import cycle as cycle_mod
from ftv.core.propulsion import cycle_table
from ftv.core.propulsion.cycle import CycleDesign, CycleOperatingError, TurbojetCycle
from ftv.core.vehicle import load_vehicle

#: outputs compared, and the floor of the relative error's denominator (SI)
FIELDS = {
    "thrust_N": 1.0,
    "mdot_air_kg_s": 1e-3,
    "mdot_primary_kg_s": 1e-3,
    "mdot_bleed_kg_s": 1e-3,
    "mdot_fuel_kg_s": 1e-5,
    "EGT_K": 1.0,
    "TIT_K": 1.0,
    "N_frac": 1e-3,
    "pt5_Pa": 1.0,
}
REL_TOL = 1e-6  # issue 14: interpolation error against the full cycle


@pytest.fixture(scope="module")
def design():
    return CycleDesign.from_vehicle(load_vehicle())


@pytest.fixture(scope="module")
def cycle(design):
    return TurbojetCycle(design)


def _operating_points(n, seed):
    """Random points over the operating range: altitude 0-1500 m (+-15 K off ISA), Mach
    0-0.5, spool idle..max, bleed 0 or up to 0.2."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        at = isa(rng.uniform(0.0, 1500.0))
        T0 = at.T_K + rng.uniform(-15.0, 15.0)
        V = rng.uniform(0.0, 0.5) * math.sqrt(1.4 * 287.05 * T0)
        b = 0.0 if rng.random() < 0.4 else rng.uniform(0.0, 0.2)
        yield rng.uniform(1.0 / 3.0, 1.0), T0, at.p_Pa, V, b


@pytest.mark.parametrize("seed", [1, 2])
def test_fast_cycle_matches_full_cycle_within_1e6(cycle, seed):
    worst = dict.fromkeys(FIELDS, 0.0)
    n_ok = 0
    for N, T0, p0, V, b in _operating_points(90, seed):
        try:
            e = cycle.point(N, T0, p0, V, b, exact=True)
        except CycleOperatingError:
            with pytest.raises(CycleOperatingError):
                cycle.point(N, T0, p0, V, b)
            continue
        a = cycle.point(N, T0, p0, V, b)
        n_ok += 1
        for k, floor in FIELDS.items():
            ev, av = getattr(e, k), getattr(a, k)
            worst[k] = max(worst[k], abs(av - ev) / max(abs(ev), floor))
        assert abs(a.match_residual) < 1e-6
    assert n_ok > 60
    assert max(worst.values()) <= REL_TOL, worst


def test_fast_cycle_is_smooth_in_spool_speed(cycle):
    """C2 in N (what the trim's Jacobian needs): third differences of thrust on a fine
    grid are small against the second differences, in the unbled and the bled engine."""
    N = np.linspace(0.45, 0.95, 201)
    for b in (0.0, 0.1):
        F = np.array([cycle.point(x, 288.15, 101325.0, 80.0, b).thrust_N for x in N])
        d2 = np.diff(F, 2)
        assert np.max(np.abs(np.diff(d2))) < 2e-2 * np.max(np.abs(d2))


def test_cache_round_trip_gives_identical_points(design, tmp_path, monkeypatch):
    """The stored tables (npz) load to the same splines as the in-process build: every
    output bit for bit, and the stored calibration is the exact one."""
    monkeypatch.setattr(cycle_table, "CACHE_DIR", tmp_path)
    path = cycle_mod.warm_tables(design)
    assert path.parent == tmp_path and path.is_file()
    loaded = cycle_table.load(design)
    built = cycle_table.to_tables(cycle_mod.tabulate(design))
    assert loaded[0] == built[0]
    assert loaded[0] == cycle_mod._calibrate_exact(design).__dict__
    c_load, c_built = TurbojetCycle(design), TurbojetCycle(design)
    c_load._tau2, c_load._S2, c_load._D2 = (loaded[1][k] for k in ("tau2", "S2", "D2"))
    c_load._tau3, c_load._S3, c_load._D3 = (loaded[1][k] for k in ("tau3", "S3", "D3"))
    c_built._tau2, c_built._S2, c_built._D2 = (built[1][k] for k in ("tau2", "S2", "D2"))
    c_built._tau3, c_built._S3, c_built._D3 = (built[1][k] for k in ("tau3", "S3", "D3"))
    for args in _operating_points(20, 5):
        try:
            r1 = c_load.point(*args)
        except CycleOperatingError:
            continue
        assert r1 == c_built.point(*args)


def test_cache_key_follows_the_design(design):
    other = CycleDesign(**{**design.__dict__, "eta_c": design.eta_c * 0.99})
    assert cycle_table.key(other) != cycle_table.key(design)
    assert cycle_table.key(CycleDesign(**design.__dict__)) == cycle_table.key(design)


def test_memoised_point_is_the_computed_point(cycle):
    args = (0.8, 280.0, 95000.0, 70.0, 0.07)
    first = cycle.point(*args)
    assert cycle.point(*args) is first  # second call: from the memo
    assert cycle._point(*args, False) == first


def test_bled_fuel_air_is_the_operating_points_own_float(cycle):
    """``bled_fuel_air`` (the bleed iterations' short cut) gives bit for bit the fuel-air
    ratio of the full tabulated point over the operating range, and refuses what the
    point refuses, with the same message."""
    n = 0
    for N, T0, p0, V, b in _operating_points(300, 3):
        try:
            want = cycle._point(N, T0, p0, V, b, False).fuel_air_ratio
        except ValueError as exc:
            with pytest.raises(type(exc)) as got:
                cycle.bled_fuel_air(N, T0, p0, V, b)
            assert str(got.value) == str(exc)
            continue
        assert cycle.bled_fuel_air(N, T0, p0, V, b) == want
        n += 1
    assert n > 250
    with pytest.raises(cycle_mod.CycleRangeError, match="bleed fraction 0.5 is outside"):
        cycle.bled_fuel_air(0.9, 288.15, 101325.0, 50.0, 0.5)
