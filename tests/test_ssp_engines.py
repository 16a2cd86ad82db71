"""The SSP in engines that are not ours: what the matrix of tests/test_ssp_variants.py
(every variant archive in libcosim, Ecos, fmpy.ssp and cofmupy against our master) rests
on (issue 12 section 3, issue 29).

Here: each variant of the SSP, trimmed when the test runs, flies from its own trim (and a
swap that moves the trim says so); the cofmupy configuration refuses what cofmupy 1.0.0
cannot set; the cofmupy venv (``ssp_fixtures/cofmupy_env.py``: it pins pythonfmu 0.6.3)
lives in the user's cache and is made or skipped as the network allows.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import pytest

from ftv.core.models.rigid_body import STATE_NAMES
from ftv.master.system import CoSimSystem
from ftv.ssp.archive import pack_ssp
from ftv.ssp.write import write_ssp_directory

H = 0.01
CRUISE_V, CRUISE_H = 80.0, 0.0
TRIMMED = ("default", "external-air")


@pytest.fixture(scope="module")
def trimmed(built_fmus, tmp_path_factory):
    """The SSP as build_fmus.py writes it, trimmed now for the default and external-air
    variants (the other variants keep the default's trim)."""
    from ftv.trim import api

    d = tmp_path_factory.mktemp("ssp_trimmed")
    write_ssp_directory(built_fmus, d, initial_state={"u_0": CRUISE_V, "h_0": CRUISE_H})
    trims = {}
    for name in TRIMMED:
        with CoSimSystem(d, name) as s:
            res = api.trim_phase(s, "cruise", V=CRUISE_V, h=CRUISE_H)
        assert res.feasible, (name, res.message)
        trims[name] = {
            "controls": {f"{k}_cmd": v for k, v in res.controls.items()},
            "initial_state": {f"{n}_0": v for n, v in zip(STATE_NAMES, res.state, strict=True)},
        }
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every given value lands in a parameter
        write_ssp_directory(
            built_fmus,
            d,
            controls=trims["default"]["controls"],
            initial_state=trims["default"]["initial_state"],
            variant_trims=trims,
        )
    archive = pack_ssp(d, tmp_path_factory.mktemp("ssp_archive") / "CTAT.ssp")
    return {"dir": d, "archive": archive, "trims": trims}


def _cofmupy_python_or_skip(make) -> Path:
    """``make()`` (the cofmupy venv's Python). Skipped only when pip itself reports that
    it cannot reach the package index, and never with CI=true (CI reaches PyPI: there a
    venv that cannot be made fails the test)."""
    from tests.ssp_fixtures import cofmupy_env

    try:
        return make()
    except cofmupy_env.NoNetwork as exc:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI: the cofmupy venv must be made here, but {exc}")
        said = [ln for ln in str(exc).splitlines() if cofmupy_env._NO_NETWORK.search(ln)]
        pytest.skip(f"cofmupy venv not made, no network to the package index: {said[:1]}")


def test_cofmupy_venv_without_network_skips_but_never_under_ci(monkeypatch):
    from tests.ssp_fixtures import cofmupy_env

    def offline():
        raise cofmupy_env.NoNetwork(
            "pip cannot reach the package index:\nWARNING: Retrying "
            "... Failed to establish a new connection"
        )

    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no network"):
        _cofmupy_python_or_skip(offline)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI: the cofmupy venv must be made"):
        _cofmupy_python_or_skip(offline)
    # and only pip's own network errors count as "no network"
    refused = "ERROR: ... Failed to establish a new connection: [Errno 111] Connection refused"
    assert cofmupy_env._NO_NETWORK.search(refused)
    assert not cofmupy_env._NO_NETWORK.search(
        "ERROR: No matching distribution found for cofmupy==1.0.0"
    )


def test_cofmupy_configuration_refuses_what_cofmupy_cannot_set(trimmed, tmp_path):
    # cofmupy 1.0.0 sets every initialization value with fmi2SetReal (it stopped on the
    # Controls' String schedule, issue 12): a parameter set binding a Boolean other than
    # the FMU's start value (start_steady = true, built by hand: the FMU starts at its
    # spool_*_0, false) is refused, naming it, instead of written into a configuration
    # that fails in cofmupy (one equal to it is left out: tests/test_autopilot_modes.py)
    import shutil

    from ftv.master.cofmupy import CofmupyConfigError, configuration

    ssp = shutil.copytree(trimmed["dir"], tmp_path / "ssp")
    ssv = ssp / "resources" / "CTAT_engine.ssv"
    text = ssv.read_text(encoding="utf-8")
    boolean = '<ssv:Parameter name="start_steady"><ssv:Boolean value="true"/></ssv:Parameter>'
    ssv.write_text(text.replace("<ssv:Parameters>", "<ssv:Parameters>" + boolean, 1))
    with pytest.raises(CofmupyConfigError, match=r"engine\.start_steady = True \(Boolean\)"):
        configuration(ssp)


# ------------------------------------------------------- each variant flies in trim


def _flight(archive, variant=None, swaps=None, **fly_kw):
    from ftv.trim.flight import fly

    warned: list[str] = []
    with CoSimSystem(archive, variant, swaps=swaps) as s:
        res = fly(s, 5.0, H, progress=False, warn=warned.append, **fly_kw)
    return res["final"], warned


def test_each_variant_flies_from_its_own_trim(trimmed):
    # external-air.ssd used to carry the default's controls: theta 4.69 rad after 15 s
    final, _ = _flight(trimmed["archive"], "external-air")
    theta0 = trimmed["trims"]["external-air"]["initial_state"]["theta_0"]
    assert final["airframe.theta"] == pytest.approx(theta0, abs=1e-4)
    assert final["airframe.V"] == pytest.approx(CRUISE_V, rel=1e-5)
    assert abs(final["airframe.h"] - CRUISE_H) < 1e-3
    # and it is not the default's trim: the external supply costs the engines nothing
    dflt, ext = (trimmed["trims"][n]["controls"]["throttle_L_cmd"] for n in TRIMMED)
    assert ext < dflt - 0.05


def test_a_swap_that_moves_the_trim_warns_and_retrim_trims_again(trimmed, built_fmus):
    swap = {"bleed_penalty": built_fmus / "BleedPenaltyExternal.fmu"}
    final, warned = _flight(trimmed["archive"], swaps=swap, swapped=True)
    assert len(warned) == 1 and "--retrim" in warned[0] and "der_u" in warned[0]
    # every residual with its own unit, in the syntax pint reads
    assert re.search(r"der_u = \S+ m/s\*\*2", warned[0]), warned[0]
    assert (
        abs(final["airframe.theta"] - trimmed["trims"]["default"]["initial_state"]["theta_0"])
        > 1e-2
    )
    # re-trimmed, the swapped default flies as the external-air variant's own trim does
    final, warned = _flight(trimmed["archive"], swaps=swap, swapped=True, retrim=True)
    assert warned == []
    own, _ = _flight(trimmed["archive"], "external-air")
    for n in ("airframe.theta", "airframe.V", "airframe.h", "airframe.u", "airframe.w"):
        assert final[n] == pytest.approx(own[n], rel=1e-5, abs=1e-5), n
    # a swap that does not move the trim says nothing: the same FMU as the SSP's
    _, warned = _flight(
        trimmed["archive"], swaps={"bleed_penalty": built_fmus / "BleedPenaltyEngine.fmu"},
        swapped=True,
    )  # fmt: skip
    assert warned == []


def test_the_cofmupy_venv_lives_outside_the_checkout(monkeypatch, tmp_path):
    """Issue 26: the 0.9 GiB venv is a per-machine cache, never a folder in the checkout
    (a fresh clone's `git status` stays clean, and every clone reuses one venv)."""
    import importlib

    from tests.ssp_fixtures import cofmupy_env

    root = Path(__file__).resolve().parent.parent
    assert root not in cofmupy_env.VENV.parents
    monkeypatch.delenv("FTV_COFMUPY_VENV", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert importlib.reload(cofmupy_env).VENV == tmp_path / "cache" / "ftv" / "venv-cofmupy"
    monkeypatch.setenv("FTV_COFMUPY_VENV", str(tmp_path / "mine"))
    assert importlib.reload(cofmupy_env).VENV == tmp_path / "mine"
    monkeypatch.undo()
    importlib.reload(cofmupy_env)
