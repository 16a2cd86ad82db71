"""Every closed-loop variant starts in equilibrium and flies level (issue 29).

The autopilot's integrators ``xi_V_0``, ``xi_gamma_0`` are bound at the trim of the
variant (ftv.autopilot.closed_loop.trimmed_integrators): the default's are the FMU's start
0 (its trim is the design point), external-air's and tabulated-map's are solved at the
build. Checked against the open-loop variant's trim, which the closed loop's solve does
not use: at t = 0 the autopilot commands that trim's throttle and secondary flows, and the
15 s flight stays at its 80 m/s, h = 0 (before: closed-loop-external-air climbed 13.4 m
and ended 3.6 m high, 0.09 m/s slow; closed-loop-tabulated-map 0.097 m off).
"""

from __future__ import annotations

import zipfile

import pytest
from lxml import etree

from ftv.master.system import CoSimSystem
from ftv.ssp.system import CLOSED_LOOP, VARIANTS
from ftv.ssp.validate import NS
from ftv.ssp.write import parameter_set_file

COMMANDS = ("throttle_L", "throttle_R", "ms_pitch_L", "ms_pitch_R", "ms_yaw")


def _trim_controls(archive, base: str) -> dict[str, float]:
    """The open-loop variant's trimmed commands, as its controls' set binds them."""
    with zipfile.ZipFile(archive) as z:
        root = etree.fromstring(z.read(parameter_set_file(VARIANTS[base], "controls")))
    return {
        p.get("name")[: -len("_cmd")]: float(p[0].get("value"))
        for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS)
        if p.get("name").endswith("_cmd")
    }


@pytest.mark.parametrize("variant", list(CLOSED_LOOP.open_loop))
def test_a_closed_loop_variant_starts_at_its_open_loop_trim_and_flies_level(ctat_ssp, variant):
    trim = _trim_controls(ctat_ssp, CLOSED_LOOP.open_loop[variant])
    with CoSimSystem(ctat_ssp, variant) as s:
        s.initialize()
        asked = {n: s.get(f"{CLOSED_LOOP.instance}.{n}") for n in COMMANDS}
        res = s.simulate(15.0, 0.01, record=["airframe.h", "airframe.V"], progress=False,
                         initialized=True)  # fmt: skip
    for n in COMMANDS:  # the trim the solve never saw: 1e-9 (the trim's own tolerance)
        assert asked[n] == pytest.approx(trim[n], abs=1e-9), (variant, n)
    h = [row[1] for row in res["rows"]]
    V = [row[2] for row in res["rows"]]
    print(f"\n{variant}: max |h| {max(map(abs, h)):.2e} m, max |V - 80| "
          f"{max(abs(v - 80.0) for v in V):.2e} m/s over 15 s")  # fmt: skip
    # level: measured 7e-12 m (closed-loop), 7e-14 m (external-air), 3e-11 m (tabulated)
    assert max(map(abs, h)) < 1e-8, variant
    assert max(abs(v - 80.0) for v in V) < 1e-8, variant


def test_an_untrimmed_start_leaves_the_integrators_at_0_and_says_so(
    built_fmus, ssp_default, tmp_path
):
    # the test SSP starts every variant at the default's (untrimmed) start: no integrator
    # values make external-air's start an equilibrium, and the writer binds none, naming it
    import shutil

    from ftv.autopilot.ssp import write_autopilot_ssv, write_closed_loop_variants
    from ftv.core.autopilot import OuterLoops, default_schedule_text

    d = shutil.copytree(ssp_default, tmp_path / "ssp")
    write_autopilot_ssv(d / "resources" / "CTAT_autopilot.ssv", default_schedule_text(),
                        OuterLoops())  # fmt: skip
    with pytest.warns(UserWarning, match=r"closed-loop-external-air: .*no trim of the variant"):
        write_closed_loop_variants(d, built_fmus)
    own = d / parameter_set_file(VARIANTS["external-air"], CLOSED_LOOP.instance)
    assert b"xi_V_0" not in own.read_bytes()
