"""``ftv build --vehicle``: the example heavier vehicle CTAT-H (examples/vehicles/ctat_heavy:
60 kg instead of 46 kg, engines rated 230 N instead of 190 N), built once per session.

Its FMUs must carry its own data (static thrust at full throttle is its rating, a
regression check of the embedding), and its cruise trim must differ from the CTAT's in
the direction physics says, with the vertical force balance of each trim closed by the
plain-Python aerodynamic model (a second method, outside the FMUs).
"""

import math
from pathlib import Path

import pytest

import ftv
from ftv import builder
from ftv.core.aero.model import AeroModel
from ftv.core.environment.atmosphere import isa
from ftv.core.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ROOT / "examples" / "vehicles" / "ctat_heavy"
G0 = 9.80665


@pytest.fixture(scope="session")
def heavy(tmp_path_factory):
    out = tmp_path_factory.mktemp("heavy") / "build"
    return builder.build(out, HEAVY, trim=False, verbose=False)  # the test trims it


def _static_thrust(fmu: Path, tmp: Path) -> float:
    from ftv.builder.conformance import _Unit

    u = _Unit(fmu, tmp)
    try:
        u.start()
        # the spools steady at the throttle (the engine's start is the trim's given spools)
        u.set(start_steady=True, throttle_L=1.0, throttle_R=1.0, h=0.0, V=0.0)
        return u.get("thrust_L")
    finally:
        u.close()


@pytest.mark.regression
def test_heavy_build_layout_and_data(heavy, built_fmus, tmp_path):
    """Layout, and a regression check of the embedding: each build's engine reproduces the
    static thrust its own engine.toml is calibrated to (230 N heavy, 190 N CTAT)."""
    assert heavy["vehicle"] == "CTAT-H"
    assert sorted(p.name for p in heavy["fmus"]) == sorted(f"{c}.fmu" for _, c in builder.FMUS)
    assert heavy["ssp"].name == "CTAT-H.ssp" and heavy["ssp"].is_file()
    # regression checks of the embedding: each FMU reads its own vehicle's data
    assert _static_thrust(heavy["fmus"][0].parent / "TwinEngine.fmu", tmp_path / "h") == (
        pytest.approx(230.0, rel=1e-3)
    )
    assert _static_thrust(built_fmus / "TwinEngine.fmu", tmp_path / "c") == pytest.approx(
        190.0, rel=1e-3
    )
    with ftv.open_system(heavy["ssp"]) as s:
        assert s.get("airframe.m") == pytest.approx(60.0)


def _cruise(ssp):
    with ftv.open_system(ssp) as s:
        tp = s.trim("cruise", speed="288 km/h")
        s.start_from(tp)
        tr = s.get("coflow_map.thrust_ratio_L")
        m = s.get("airframe.m")
        ram = s.get("engine.ram_drag_L")
        assert s.get("nozzle.thrust_turned") == 1  # "gross": the jet is turned, not T
    return tp.to_dict(), tr, m, ram


def _vertical_balance(d, tr, m, ram, aero):
    """Body-z force balance (seed eq. 4, level cruise, q = 0): the aerodynamic force
    q S (CL cos a + CD sin a) carries m g cos(theta) plus the nozzles' downward force: the
    turned jet, tr (T + D) sin(alpha_T) per engine, with the ram drag D along the flight
    path (its body-z part D sin(alpha) pointing up; the nozzle's "gross" convention)."""
    a, th = math.radians(d["alpha_deg"]), math.radians(d["theta_deg"])
    V = d["V_m_s"]
    atm = isa(d["altitude_m"])
    CL, CD = aero.coefficients(a, 0.0, V / atm.a_m_s, V, 0, 0, 0, 0, 0)[:2]
    qS = 0.5 * atm.rho_kg_m3 * V * V * aero.S
    aero_up = qS * (CL * math.cos(a) + CD * math.sin(a))
    s_t = math.sin(math.radians(d["tv_pitch_left_deg"]))
    jets_down = sum(-(T + ram) * tr * s_t - ram * math.sin(a) for T in d["thrust_N"])
    return aero_up, m * G0 * math.cos(th) + jets_down


def test_heavy_trims_differ_as_physics_says(heavy, ssp_default):
    ctat, tr_c, m_c, ram_c = _cruise(ssp_default)
    hvy, tr_h, m_h, ram_h = _cruise(heavy["ssp"])
    assert ctat["feasible"] and hvy["feasible"]
    assert (m_c, m_h) == (pytest.approx(46.0), pytest.approx(60.0))
    aero = AeroModel.from_vehicle(load_vehicle())  # same airframe geometry for both
    for d, tr, m, ram in ((ctat, tr_c, m_c, ram_c), (hvy, tr_h, m_h, ram_h)):
        up, need = _vertical_balance(d, tr, m, ram, aero)
        assert up == pytest.approx(need, rel=5e-3)
    # more weight at the same speed: more lift, so a higher angle of attack ...
    assert hvy["alpha_deg"] > ctat["alpha_deg"] + 0.2
    # ... more (induced) drag, so more thrust ...
    assert sum(hvy["thrust_N"]) > sum(ctat["thrust_N"])
    # ... and, the airframe being statically stable (Cm_alpha < 0), a larger nose-up
    # pitching moment from the jets: more thrust vectoring and more secondary air
    a = math.radians(ctat["alpha_deg"])
    cm = [aero.coefficients(x, 0, 80 / 340.294, 80.0, 0, 0, 0, 0, 0)[4] for x in (a, a + 0.01)]
    assert cm[1] < cm[0]
    assert hvy["tv_pitch_left_deg"] < ctat["tv_pitch_left_deg"] < 0  # negative: nose up
    assert hvy["secondary_flow_pct"][0] > ctat["secondary_flow_pct"][0]
    # the bigger engines burn more fuel for the job
    assert hvy["fuel_flow_kg_s"] > ctat["fuel_flow_kg_s"]


def test_build_refuses_a_folder_with_user_files(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(builder.BuildError, match="notes.txt"):
        builder.build(tmp_path, only=["Controls"], verbose=False)
    assert (tmp_path / "notes.txt").read_text() == "mine"
    with pytest.raises(builder.BuildError, match="no such FMU"):
        builder.build(tmp_path / "new", only=["Wing"], verbose=False)


def test_cli_build_names_a_bad_request(tmp_path, capsys):
    from ftv import cli

    rc = cli.main(["build", "--vehicle", str(tmp_path / "none"), "--out", str(tmp_path / "b")])
    assert rc == 2 and "no such directory" in capsys.readouterr().err
    rc = cli.main(["build", "--only", "Wing", "--out", str(tmp_path / "b")])
    assert rc == 2 and "choose from Controls" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_build_fmus_py_keeps_its_functions():
    import build_fmus

    assert build_fmus.FMUS == builder.FMUS
    for name in ("build_all", "cruise_trim", "write_ssp", "main"):
        assert callable(getattr(build_fmus, name))


def _too_heavy(tmp_path) -> Path:
    """A copy of CTAT-H at 600 kg: its 230 N engines cannot hold the 288 km/h cruise."""
    import shutil

    v = tmp_path / "ctat_600kg"
    shutil.copytree(HEAVY, v)
    f = v / "airframe.toml"
    text = f.read_text(encoding="utf-8")
    assert text.count("m = { value = 60.0,") == 1
    f.write_text(text.replace("m = { value = 60.0,", "m = { value = 600.0,"), encoding="utf-8")
    return v


def test_a_cruise_that_does_not_trim_leaves_the_ssp_folder_as_it_was(heavy, tmp_path):
    """Found by a trial: the SSP was written untrimmed into the output before the trim, so
    a failed build left a system that flies (and falls) without a word."""
    from ftv.builder import make

    ssp_dir = tmp_path / "ssp"
    with pytest.raises(make.CruiseNotTrimmed, match=r"'CTAT-H'.*throttle.*--no-trim"):
        make.write_system(heavy["fmus"][0].parent, ssp_dir, _too_heavy(tmp_path))
    assert not ssp_dir.exists()


def test_cli_build_of_a_vehicle_that_does_not_trim_is_exit_3(tmp_path, capsys):
    from ftv import cli

    out = tmp_path / "b"
    rc = cli.main(["build", "--vehicle", str(_too_heavy(tmp_path)), "--out", str(out),
                   "--fmi", "2"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 3, err
    assert err.count("ftv") == 1 and "does not trim (throttle" in err and "--no-trim" in err
    assert not list(out.glob("ssp/*.ssd"))  # no untrimmed system left to fly
