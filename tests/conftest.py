"""Test configuration: the repository root is importable (``ftv``, ``components``), and the
fixtures several test files share: the vehicle data, the sea-level-static (SLS) ambient, the
built FMUs and an SSP of them."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


import pytest  # noqa: E402

# The installed pythonfmu and pythonfmu3 imported first, as a host that has them: an FMU
# run in this process then uses them, not a staged copy of its own (without the builder's
# binaries), and the many tests that build FMUs in this process do not depend on whether
# an FMU ran before them (ftv.fmi.edition refuses to build with such a copy; the staging
# of pythonfmu itself is tested in fresh processes: test_lazy_pythonfmu, test_code_integrity)
import pythonfmu  # noqa: E402, F401
import pythonfmu3  # noqa: E402, F401


@pytest.fixture(scope="session")
def vehicle():
    """The shipped CTAT vehicle data (ftv/data/ctat/*.toml); ``Vehicle.set`` returns a copy,
    so one instance serves every test."""
    from ftv.core.vehicle import load_vehicle

    return load_vehicle()


@pytest.fixture(scope="session")
def sls() -> tuple[float, float]:
    """Sea-level static ambient (T0 in K, p0 in Pa): the ISA sea-level values (ISO 2533),
    typed here rather than taken from ftv's own atmosphere model."""
    return (288.15, 101325.0)


@pytest.fixture(scope="session")
def seed_quadratic(vehicle):
    """The seed's co-flow map (AIAA 2006-4980 section VI, Fig. 11) written out from
    coflow.toml, independently of ftv.core.propulsion.coflow: zero below the dead zone r0,
    then delta = a0 + a1 r + a2 r^2 through (r0, 0) and the case study (rc, dc) with the
    curvature a2, saturated at delta_max. Signed r gives a signed deflection (slot side).
    Returns (delta(r) in rad, r_max)."""
    import math

    r0, rc = vehicle.si("coflow.r_dead"), vehicle.si("coflow.r_case")
    dc, a2, dmax = (vehicle.si(f"coflow.{k}") for k in ("delta_case", "a2", "delta_max"))
    a1 = (dc - a2 * (rc * rc - r0 * r0)) / (rc - r0)
    a0 = -a1 * r0 - a2 * r0 * r0
    r_max = (-a1 + math.sqrt(a1 * a1 - 4.0 * a2 * (a0 - dmax))) / (2.0 * a2)

    def delta(r: float) -> float:
        x = abs(r)
        d = 0.0 if x < r0 else dmax if x > r_max else a0 + a1 * x + a2 * x * x
        return math.copysign(d, r) if d else 0.0

    return delta, r_max


@pytest.fixture(scope="session")
def hand_cycle_sls(vehicle):
    """The max-RPM sea-level-static turbojet written out from engine.toml (two-gas model,
    Saravanamuttoo, Rogers & Cohen, Gas Turbine Theory, ch. 3), independently of
    ftv/core/propulsion/cycle.py: intake loss, compressor at PR_max and eta_c, combustor
    energy balance with h = cp (T - T_LHV), shaft balance eta_m P_turbine = P_compressor,
    turbine expansion at eta_t, unchoked nozzle expanded to ambient. Given the air and fuel
    flows (kg/s) and the combustion efficiency, returns (TIT_K, EGT_K, pt5_Pa, Ve_m_s,
    thrust_N)."""
    import math

    si = vehicle.si
    T0, p0 = 288.15, 101325.0
    cpa, cpg = si("cycle.cp_air"), si("cycle.cp_gas")
    ka = (si("cycle.gamma_air") - 1.0) / si("cycle.gamma_air")
    kg = (si("cycle.gamma_gas") - 1.0) / si("cycle.gamma_gas")
    PR, TL = si("engine.PR_max"), si("cycle.T_LHV")

    def cycle(mdot_air, mdot_fuel, eta_b):
        Tt3 = T0 * (1.0 + (PR**ka - 1.0) / si("cycle.eta_c"))
        pt4 = PR * p0 * (1.0 - si("cycle.dp_intake")) * (1.0 - si("cycle.dp_comb"))
        mp = mdot_air + mdot_fuel
        heat = mdot_air * cpa * (Tt3 - TL) + eta_b * mdot_fuel * si("cycle.LHV")
        TIT = TL + heat / (mp * cpg)
        EGT = TIT - mdot_air * cpa * (Tt3 - T0) / (si("cycle.eta_m") * mp * cpg)
        pt5 = pt4 * (1.0 - (1.0 - EGT / TIT) / si("cycle.eta_t")) ** (1.0 / kg)
        Ve = math.sqrt(2.0 * cpg * EGT * (1.0 - (p0 / pt5) ** kg))
        return TIT, EGT, pt5, Ve, mp * Ve  # V0 = 0 and pe = p0: no ram drag, no pressure thrust

    return cycle


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    """A user FMU cache of the test's own (``FTV_FMU_CACHE``), its warnings shown afresh."""
    from ftv.master import fmu_cache

    root = tmp_path / "fmus"
    monkeypatch.setenv("FTV_FMU_CACHE", str(root))
    fmu_cache._WARNED.clear()
    return root


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> Path:
    """The eight component FMUs, built once per test session from components/."""
    import build_fmus

    d = tmp_path_factory.mktemp("built_fmus")
    build_fmus.build_all(verbose=False, dest=d)
    return d


_SMALL_STUDY = """
[study]
name = "small"

[system]
ssp = "{ssp}"

[run]
thrust_margin = true
chunk_size = 2

[inputs]
altitude = "0 m"

[[case]]
name = "cruise"
phase = "cruise"
[case.inputs]
speed = {{ from = "150 km/h", to = "480 km/h", num = 4 }}

[[case]]
name = "turn"
phase = "turn"
[case.inputs]
speed = ["216 km/h", "288 km/h"]
bank = ["20 deg", "40 deg"]
variant = ["default", "external-air"]
"""


class _StudySpecs:
    """Study spec texts (TOML) the study and CLI tests share."""

    @staticmethod
    def small(ssp: Path) -> str:
        """12 points: 4 cruise speeds, and 2 speeds x 2 banks x 2 variants of turns."""
        return _SMALL_STUDY.format(ssp=Path(ssp).as_posix())

    @staticmethod
    def head(ssp: Path, phase: str) -> str:
        """The [system] and [run] tables of a one-phase spec; append [inputs]."""
        return f'[system]\nssp = "{Path(ssp).as_posix()}"\n[run]\nphase = "{phase}"\n'


@pytest.fixture(scope="session")
def study_spec() -> _StudySpecs:
    return _StudySpecs()


@pytest.fixture(scope="session")
def ctat_ssp() -> Path:
    """The default system's archive, ``ssp/CTAT.ssp`` (built if it is missing)."""
    from ftv.builder.default_system import default_ssp

    ssp = ROOT / "ssp" / "CTAT.ssp"
    return ssp if ssp.is_file() else default_ssp(build=True)


@pytest.fixture(scope="session")
def ssp_default(built_fmus, tmp_path_factory) -> Path:
    """An SSP directory of the real FMUs (untrimmed controls, sea-level 80 m/s start)."""
    from ftv.ssp.write import write_ssp_directory

    out = tmp_path_factory.mktemp("ssp_default")
    write_ssp_directory(built_fmus, out, initial_state={"u_0": 80.0, "h_0": 0.0})
    return out


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "soak: many fresh host processes per FMU, asserting no crash and no non-zero exit "
        "(run by default; deselect with -m 'not soak')",
    )


@pytest.fixture(scope="session")
def clean_venv(tmp_path_factory) -> Path:
    """Python of a venv holding only numpy, scipy and fmpy (no ftv, no pythonfmu)."""
    import subprocess
    import venv

    env_dir = tmp_path_factory.mktemp("clean_venv") / "venv"
    venv.EnvBuilder(with_pip=True, system_site_packages=False).create(env_dir)
    py = env_dir / "bin" / "python"
    pip = subprocess.run([py, "-m", "pip", "install", "-q", "numpy", "scipy", "fmpy"],
                         capture_output=True, text=True)  # fmt: skip
    assert pip.returncode == 0, f"pip install numpy scipy fmpy failed:\n{pip.stderr}"
    return py
