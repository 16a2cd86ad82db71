"""The autopilot's modes are tunable Integer parameters (issue 29: the closed loop in cofmupy).

``vertical_mode`` and ``lateral_mode`` are configuration that no component drives: tunable
parameters (FMI 2.0 sec. 4.2.4 and FMI 3.0 Step Mode let a host set a tunable parameter
between communication points), so that every input of the Autopilot is a Real (cofmupy
1.0.0 sets every input with fmi2SetReal). Checked here: the declaration in both editions;
a mode switched in flight through our master (FMI 2.0 and 3.0) moves the commands exactly
at the rate limits the parameter set gives (closed form); a fixed parameter set while
stepping is refused by the master and by the FMU, naming it; the cofmupy configuration
of a closed-loop variant leaves out a non-Real value equal to the FMU's start and refuses
one that differs (engine ``start_steady = true``, a Boolean, among them: the engines start
at the bound spools, Reals, with the FMU's start ``start_steady = false``).
"""

from __future__ import annotations

import logging
import zipfile

import pytest
from fmpy import read_model_description

from ftv.builder.default_system import fmi3_ssp
from ftv.master.cofmupy import CofmupyConfigError, configuration
from ftv.master.errors import MasterError
from ftv.master.system import CoSimSystem
from ftv.ssp.archive import extract_ssp

H = 0.01
MODES = {"vertical_mode": (1, 0, 2), "lateral_mode": (0, 0, 1)}  # start, min, max


@pytest.fixture(scope="module", autouse=True)
def _built_first(built_fmus):
    """The session's FMU build before any FMU runs in this process: an FMU run here puts
    the copy of pythonfmu its resources carry (no binaries) into sys.modules, and a later
    build in the process imports that copy and fails ("pythonfmu produced no
    binaries/linux64/Controls.so"; ftv.fmi.edition.Edition.builder)."""


@pytest.fixture(scope="module")
def editions(ctat_ssp) -> dict:
    return {"fmi2": ctat_ssp, "fmi3": fmi3_ssp()}


@pytest.mark.parametrize("edition", ["fmi2", "fmi3"])
def test_the_modes_are_tunable_integer_parameters(editions, edition, tmp_path):
    with zipfile.ZipFile(editions[edition]) as zf:
        (tmp_path / "Autopilot.fmu").write_bytes(zf.read("resources/Autopilot.fmu"))
    md = read_model_description(str(tmp_path / "Autopilot.fmu"))
    by_name = {v.name: v for v in md.modelVariables}
    for name, (start, lo, hi) in MODES.items():
        v = by_name[name]
        assert (v.causality, v.variability) == ("parameter", "tunable"), name
        assert v.type == ("Integer" if edition == "fmi2" else "Int32"), name
        assert (int(v.start), int(v.min), int(v.max)) == (start, lo, hi), name
    # every input a Real (cofmupy sets them all with fmi2SetReal); no output depends on
    # a mode (a dependency names inputs only)
    assert {v.type for v in md.modelVariables if v.causality == "input"} == {
        "Real" if edition == "fmi2" else "Float64"
    }
    modes = {by_name[n] for n in MODES}
    assert not [u for u in md.outputs if modes & set(u.dependencies or ())]


def _stepping(ssp, n: int) -> CoSimSystem:
    s = CoSimSystem(ssp, "closed-loop", algorithm="jacobi")
    s.initialize()
    s.exit_initialization()
    for _ in range(n):
        s.step(H)
    return s


@pytest.mark.parametrize("edition", ["fmi2", "fmi3"])
def test_a_mode_switched_in_flight_moves_the_commands_at_their_rate_limits(editions, edition):
    """From altitude hold and bank 0 (the start modes) to flight-path angle 0.05 rad and
    heading 0.5 rad after 0.2 s of trimmed cruise: both targets lie beyond what the rate
    limits reach in 0.5 s (0.0175 rad, 0.087 rad), so after n steps each command has
    moved by exactly n h rate (the rates bound in the closed-loop parameter set). Had the
    mode not changed, gamma_c would hold ~0 (altitude hold at h_ref) and phi_c 0."""
    n = 50
    with _stepping(editions[edition], 20) as s:
        g_rate, p_rate = s.get("autopilot.gamma_rate_max"), s.get("autopilot.phi_rate_max")
        g0, p0 = s.get("autopilot.gamma_c"), s.get("autopilot.phi_c")
        assert abs(g0) < 1e-3 and abs(p0) < 1e-9  # level, wings level
        s.set("autopilot.gamma_ref", 0.05)
        s.set("autopilot.psi_ref", 0.5)
        s.set("autopilot.vertical_mode", 0)
        s.set("autopilot.lateral_mode", 1)
        assert (s.get("autopilot.vertical_mode"), s.get("autopilot.lateral_mode")) == (0, 1)
        for _ in range(n):
            s.step(H)
        g, p = s.get("autopilot.gamma_c"), s.get("autopilot.phi_c")
    assert 0.05 - g0 > n * H * g_rate and p_rate * n * H < 0.5  # the limits bind
    assert g - g0 == pytest.approx(n * H * g_rate, abs=1e-12)
    assert p - p0 == pytest.approx(n * H * p_rate, abs=1e-12)


@pytest.mark.parametrize("edition", ["fmi2", "fmi3"])
def test_a_fixed_parameter_set_while_stepping_is_refused_naming_it(editions, edition):
    with _stepping(editions[edition], 2) as s:
        with pytest.raises(MasterError, match=r"autopilot\.xi_V_0 is a fixed parameter of "
                                              r"Autopilot\.fmu.*tunable"):  # fmt: skip
            s.set("autopilot.xi_V_0", 1.0)
        # the FMU refuses it too (the master's check bypassed): fmi2Error / fmi3Error
        comp, _ = s.component("autopilot.xi_V_0")
        with pytest.raises(MasterError, match=r"refused xi_V_0 = 1\.0: .*'xi_V_0' is fixed"):
            comp.set_value(comp.vars["xi_V_0"], 1.0, "direct")
        # a tunable one takes only values inside its declared range
        with pytest.raises(MasterError, match=r"vertical_mode = 3: outside the range \[0, 2\]"):
            s.set("autopilot.vertical_mode", 3)
        s.set("autopilot.tau_h", 5.0)  # a tunable Real: accepted, the flight goes on
        s.step(H)
        assert s.get("autopilot.tau_h") == 5.0


# ------------------------------------------------------------------ the cofmupy configuration
@pytest.fixture(scope="module")
def closed_loop_dir(ctat_ssp, tmp_path_factory):
    return extract_ssp(ctat_ssp, tmp_path_factory.mktemp("cl"))


def test_the_closed_loop_cofmupy_configuration_sets_no_mode(closed_loop_dir, caplog):
    # (the variant as bound: the engines start at the bound spools, Reals)
    with caplog.at_level(logging.INFO, logger="ftv.master.cofmupy"):
        cfg = configuration(closed_loop_dir, "closed-loop", start_inputs=False,
                            parameters={"autopilot.vertical_mode": 1})  # fmt: skip
    auto = next(f for f in cfg["fmus"] if f["id"] == "autopilot")
    assert not set(MODES) & set(auto["initialization"])
    assert all(isinstance(v, float) for f in cfg["fmus"] for v in f["initialization"].values())
    assert "autopilot.vertical_mode = 1 left out of the cofmupy configuration" in caplog.text
    engine = next(f for f in cfg["fmus"] if f["id"] == "engine")["initialization"]
    assert "start_steady" not in engine and {"spool_L_0", "spool_R_0"} <= set(engine)
    with pytest.raises(CofmupyConfigError, match=r"autopilot\.vertical_mode = 0 \(Integer\) "
                                                 r"is not the FMU's start value 1"):  # fmt: skip
        configuration(closed_loop_dir, "closed-loop", start_inputs=False,
                      parameters={"autopilot.vertical_mode": 0})  # fmt: skip


def test_the_cofmupy_configuration_refuses_a_boolean_other_than_the_start(ctat_ssp, tmp_path):
    """The closed-loop variant with a Boolean bound by hand in its engine set: start_steady
    = true (the engines steady at the autopilot's throttle, not at the bound spools):
    cofmupy cannot set it, the writer names it; bound as false (the FMU's start) it is
    left out."""
    from master_cases.engines import edited_ssp

    for value in (True, False):
        root = edited_ssp(ctat_ssp, tmp_path / str(value), "closed-loop.ssd",
                          {"engine.start_steady": value, "engine.spool_L_0": 0.85})  # fmt: skip
        if not value:
            cfg = configuration(root, start_inputs=False)
            engine = next(f for f in cfg["fmus"] if f["id"] == "engine")["initialization"]
            assert "start_steady" not in engine and engine["spool_L_0"] == 0.85
            continue
        refused = r"engine\.start_steady = True \(Boolean\) is not the FMU's start value False"
        with pytest.raises(CofmupyConfigError, match=refused):
            configuration(root, start_inputs=False)


# ------------------------------------------------------------------ cofmupy, FMI 3.0 editions
#: the closed-loop variants in cofmupy, states and outputs, as in tests/test_ssp_variants.py
#: (outputs measured 1.76e-5: der_q, closed-loop-external-air disturbed)
COFMUPY_TOL = (1e-9, 5e-5)


@pytest.mark.slow
def test_cofmupy_flies_the_fmi3_closed_loop_like_our_master(tmp_path):
    """The FMI 3.0 closed-loop variants in cofmupy against our master's Jacobi on the same
    SSP (trimmed 15 s, disturbed 5 s), and the closed loop started steady (engine
    ``start_steady = true``, a Boolean other than the start, which cofmupy sets through
    fmi3SetBoolean only: refused for the FMI 2.0 editions). The variants start at the
    bound spools: no algebraic loop at t = 0, so the states agree to round-off (0
    measured) where the steady start leaves the loop's residual (3.2e-13 after 15 s);
    the outputs lag by one exchange in cofmupy (tests/test_ssp_variants.py)."""
    from master_cases.engines import edited_ssp

    from ftv.master.cofmupy import write_configuration
    from ftv.ssp.system import CLOSED_LOOP
    from tests.ssp_fixtures import cofmupy_env
    from tests.test_ssp_engines import _cofmupy_python_or_skip
    from tests.test_ssp_variants import CASES, _compare, _job, _matrix

    python = _cofmupy_python_or_skip(lambda: cofmupy_env.python(log=print))
    ssp3 = fmi3_ssp()
    root = extract_ssp(ssp3, tmp_path / "fmi3")
    given = edited_ssp(ssp3, tmp_path / "steady", "closed-loop.ssd",
                       {"engine.start_steady": True})  # fmt: skip
    systems = {v: (root, v) for v in CLOSED_LOOP.open_loop} | {"steady": (given, None)}
    jobs, reference = [], {}
    for name, (ssp, variant) in systems.items():
        for case, (stop, values) in CASES.items():
            with CoSimSystem(ssp, variant, parameters=values, algorithm="jacobi") as s:
                names = [n for n, _ in s.output_names() if n.startswith("airframe.")]
                reference[name, case] = {"final": s.simulate(stop, H, record=names,
                                                             progress=False)["final"]}  # fmt: skip
            where = tmp_path / "cofmupy" / name / case
            config = write_configuration(ssp, where, variant, parameters=values)
            jobs.append(_job(name, case, config, names))
    out = _matrix("cofmupy", jobs, tmp_path, python=python)
    _compare("cofmupy", out, reference, dict.fromkeys(systems, COFMUPY_TOL))
