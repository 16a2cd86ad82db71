"""The closed-loop variants start where every engine can start them (issue 29).

* The engine of a closed-loop variant binds its open-loop variant's set, which starts the
  spools at the trim (``spool_*_0``, Reals; the FMU's ``start_steady`` is false): checked
  against the steady spool of the trimmed throttle by hand, N/Nmax = N_idle/N_max +
  throttle (1 - N_idle/N_max) with the seed's 108,000 rpm and the data's 36,000 rpm idle,
  so that at t = 0 no algebraic loop is left to solve (libcosim and Ecos solve none).
* The autopilot's rate-limited speed command starts from the V measured at
  initialisation, not at the first step (fmpy.ssp's first step runs on zero inputs).
* A Component lists no input that no connection drives (``ftv.ssp.write.is_connector``):
  the autopilot's references are not connectors, yet our master still sets them by name
  (``--set autopilot.V_ref=85``), and the speed command then ramps at ``accel_max`` (1
  m/s2 from the measured 80 m/s: a closed form).
"""

from __future__ import annotations

import zipfile

import pytest
from lxml import etree

from ftv.builder.default_system import variant_files
from ftv.master.system import CoSimSystem
from ftv.ssp.archive import extract_ssp
from ftv.ssp.system import CLOSED_LOOP, VARIANTS
from ftv.ssp.validate import NS
from ftv.ssp.write import parameter_set_file

#: seed Table 1 (N_max) and engine.toml's idle, typed here as the hand check's inputs
N_MAX_RPM, N_IDLE_RPM = 108000.0, 36000.0


def _values(ssv: bytes) -> dict[str, str]:
    root = etree.fromstring(ssv)
    return {
        p.get("name"): p[0].get("value") for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS)
    }


def _binding(ssd: bytes, instance: str) -> str:
    root = etree.fromstring(ssd)
    comp = root.find(f".//ssd:Component[@name='{instance}']", NS)
    return comp.find("ssd:ParameterBindings/ssd:ParameterBinding", NS).get("source")


def test_the_closed_loop_engines_start_at_the_trims_spools(ctat_ssp):
    engine = CLOSED_LOOP.starts_at_trim
    idle = N_IDLE_RPM / N_MAX_RPM
    with zipfile.ZipFile(ctat_ssp) as z:
        for variant, base in CLOSED_LOOP.open_loop.items():
            ssd = z.read(variant_files()[variant])
            assert _binding(ssd, engine) == parameter_set_file(VARIANTS[base], engine), variant
            bound = _values(z.read(_binding(ssd, engine)))
            controls = _values(z.read(parameter_set_file(VARIANTS[base], CLOSED_LOOP.replaces)))
            assert "start_steady" not in bound, variant  # the FMU's start, false
            for s in "LR":
                thr = float(controls[f"throttle_{s}_cmd"])
                N = float(bound.pop(f"spool_{s}_0"))
                assert N == pytest.approx(idle + thr * (1.0 - idle), rel=1e-14), (variant, s)


def test_our_master_starts_the_closed_loop_engines_at_the_bound_spools(ctat_ssp):
    # after initialisation the engines hold the bound spools (not the steady spool of the
    # autopilot's throttle at t = 0): nothing was solved for them
    with zipfile.ZipFile(ctat_ssp) as z:
        ssd = z.read("closed-loop-external-air.ssd")
        bound = _values(z.read(_binding(ssd, CLOSED_LOOP.starts_at_trim)))
    with CoSimSystem(ctat_ssp, "closed-loop-external-air") as s:
        s.initialize(0.0, 1.0)
        s.exit_initialization()
        for side in "LR":
            assert s.get(f"engine.spool_{side}") == float(bound[f"spool_{side}_0"])
        # the autopilot (designed on the default variant, its integrators bound at
        # external-air's trim: tests/test_closed_loop_level.py) asks external-air's trim
        # (0.594, not the default's 0.785): the engines are steady at the bound spools
        idle = N_IDLE_RPM / N_MAX_RPM
        asked = idle + s.get("autopilot.throttle_L") * (1.0 - idle)
        assert asked == pytest.approx(s.get("engine.spool_L"), abs=1e-9)


def test_no_undriven_input_is_a_connector_and_our_master_still_sets_it(ctat_ssp, tmp_path):
    root = extract_ssp(ctat_ssp, tmp_path / "ssp")
    for variant in CLOSED_LOOP.open_loop:
        tree = etree.parse(str(root / variant_files()[variant])).getroot()
        driven = {
            (c.get("endElement"), c.get("endConnector"))
            for c in tree.iterfind(".//ssd:Connection", NS)
        }
        listed = {
            (comp.get("name"), c.get("name"))
            for comp in tree.iterfind(".//ssd:Component", NS)
            for c in comp.iterfind("ssd:Connectors/ssd:Connector[@kind='input']", NS)
        }
        assert listed == driven, variant  # every listed input driven, every driven listed
        assert (CLOSED_LOOP.instance, "V_ref") not in listed
    with CoSimSystem(ctat_ssp, "closed-loop", parameters={"autopilot.V_ref": 85.0}) as s:
        res = s.simulate(2.0, 0.01, record=["autopilot.V_c", "autopilot.V_ref"], progress=False)
    final = res["final"]
    assert final["autopilot.V_ref"] == 85.0
    # rate-limited at accel_max = 1 m/s2 from the measured 80 m/s: 82 m/s after 2 s
    assert final["autopilot.V_c"] == pytest.approx(82.0, abs=1e-9)


def test_the_autopilot_starts_its_speed_command_at_initialisation(ctat_ssp, tmp_path):
    # a host whose first step runs on other inputs than those at initialisation (fmpy.ssp:
    # every connector 0.0): the rate-limited speed command starts from the V measured at
    # initialisation and moves toward V_ref at accel_max (closed form: 80 + 1 m/s2 x 10 ms)
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = extract_ssp(ctat_ssp, tmp_path / "ssp") / "resources" / "Autopilot.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    where = extract(str(fmu), str(tmp_path / "ap"))
    ident = md.coSimulation.modelIdentifier
    slave = FMU2Slave(guid=md.guid, unzipDirectory=where, modelIdentifier=ident, instanceName="ap")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([vr["V_ref"], vr["V"], vr["u"]], [85.0, 80.0, 80.0])
        slave.exitInitializationMode()
        slave.setReal([vr["V"], vr["u"]], [1.0, 1.0])  # the first step sees another V
        slave.doStep(0.0, 0.01)
        assert slave.getReal([vr["V_c"]])[0] == pytest.approx(80.0 + 1.0 * 0.01, abs=1e-12)
        slave.terminate()
    finally:
        slave.freeInstance()
