"""The derived-aerodynamics cache gives the same model as a fresh derivation and never
serves a vehicle or a method it was not made for."""

import numpy as np

from ftv.core.aero import cache, datcom
from ftv.core.vehicle import load_vehicle


def test_cache_round_trip_and_key(tmp_path, monkeypatch):
    monkeypatch.setattr(cache, "CACHE_DIR", tmp_path)
    v = load_vehicle()
    path = cache.warm(v)
    assert path.parent == tmp_path
    fresh = datcom.derive(v)
    got = cache.derive_cached(v)
    assert got.coeffs.keys() == fresh.coeffs.keys()
    for k in fresh.coeffs:
        assert np.array_equal(got.coeffs[k], fresh.coeffs[k])
    assert got.alpha_range == fresh.alpha_range and got.info == fresh.info
    # a changed planform has another key: it is derived, not served from the cache
    v2 = v.set("planform.taper", 0.3) if "planform.taper" in v else v.set("geometry.b", 2.3)
    assert cache.key(v2) != cache.key(v)
    assert not cache._path(v2).exists()
