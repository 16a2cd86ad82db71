"""The master's coupling-error estimate, step-size control with rollback and loop solver
(issue 31), on systems of the first-order lag fixture (tests/fmi_fixtures/lag_slave.py),
whose zero-order-hold step is exact in closed form:

    y(t + h) = k u + (y(t) - k u) exp(-h / tau)    (u held over the step)

Two lags coupled through their states (A.y -> B.u, B.y -> A.u) are the linear system
y' = M y, whose exact flow is expm(M h) (scipy, a second method not sharing the
master's code); the estimate the master makes (a re-take with midpoint-held inputs) is
computed by hand from the same closed form. Coupled through their feed-through outputs
(e = k u - y: A.e -> B.u, B.e -> A.u) they are an algebraic loop with the closed-form
solution u_A = (k_B y_A + y_B) / (k_A k_B - 1).
"""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from test_cli import ftv as run_ftv

from ftv.fmi.build import build_fmu
from ftv.master.system import CoSimSystem

FIX = Path(__file__).parent / "fmi_fixtures"
SSD_NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
#: (k, tau s, y0 m/s) of the two lags
A, B = (1.0, 0.5, 1.0), (0.8, 0.2, -0.5)


@pytest.fixture(scope="module")
def lag_fmu(tmp_path_factory) -> Path:
    return build_fmu(FIX / "lag_slave.py", tmp_path_factory.mktemp("lag_fmu"))


def _ssv(name: str, k: float, tau: float, y0: float) -> str:
    rows = "".join(
        f'<ssv:Parameter name="{n}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
        for n, v in (("k", k), ("tau", tau), ("y0", y0))
    )
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet {SSD_NS} version="1.0" '
        f'name="{name}"><ssv:Parameters>{rows}</ssv:Parameters></ssv:ParameterSet>\n'
    )


def lag_pair(d: Path, fmu: Path, a=A, b=B, out: str = "y") -> Path:
    """An SSP folder: lags A and B, ``A.<out> -> B.u`` and ``B.<out> -> A.u``."""
    (d / "resources").mkdir(parents=True)
    shutil.copy(fmu, d / "resources" / fmu.name)
    conn = "".join(
        f'<ssd:Connector name="{n}" kind="{kind}"><ssc:Real/></ssd:Connector>'
        for n, kind in (("u", "input"), ("y", "output"), ("e", "output"))
    )
    comps = ""
    for name, p in (("A", a), ("B", b)):
        (d / "resources" / f"{name}.ssv").write_text(_ssv(name, *p))
        comps += (
            f'<ssd:Component name="{name}" type="application/x-fmu-sharedlibrary" '
            f'source="resources/{fmu.name}"><ssd:Connectors>{conn}</ssd:Connectors>'
            f'<ssd:ParameterBindings><ssd:ParameterBinding source="resources/{name}.ssv"/>'
            "</ssd:ParameterBindings></ssd:Component>"
        )
    links = "".join(
        f'<ssd:Connection startElement="{s}" startConnector="{out}" endElement="{e}" '
        'endConnector="u"/>'
        for s, e in (("A", "B"), ("B", "A"))
    )
    (d / "SystemStructure.ssd").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription {SSD_NS} '
        'version="1.0" name="Lags"><ssd:System name="Lags"><ssd:Elements>'
        f"{comps}</ssd:Elements><ssd:Connections>{links}</ssd:Connections></ssd:System>"
        '<ssd:DefaultExperiment startTime="0" stopTime="1"/></ssd:SystemStructureDescription>\n'
    )
    return d


@pytest.fixture(scope="module")
def pair(lag_fmu, tmp_path_factory) -> Path:
    return lag_pair(tmp_path_factory.mktemp("pair") / "ssp", lag_fmu)


def _zoh(a, b, h, pa=A, pb=B):
    """One zero-order-hold step of the pair (the lag's closed form), inputs u_A = b, u_B = a."""
    (ka, ta, _), (kb, tb, _) = pa, pb
    ea, eb = math.exp(-h / ta), math.exp(-h / tb)
    return ka * b + (a - ka * b) * ea, kb * a + (b - kb * a) * eb


def _held(a, b, ma, mb, h):
    """One step of the pair with the inputs held at u_A = ma, u_B = mb."""
    (ka, ta, _), (kb, tb, _) = A, B
    return ka * ma + (a - ka * ma) * math.exp(-h / ta), kb * mb + (b - kb * mb) * math.exp(-h / tb)


def _hand_estimate(a, b, h, before=None):
    """The master's estimate by hand: the step again with each input held at the mean of
    its values at t and (predicted by the ZOH step) t + h ("midpoint"), or, given the
    states ``before`` one step earlier, at u(t) + (u(t) - u(t - h)) / 2 ("extrapolated")."""
    a0, b0 = _zoh(a, b, h)
    if before is None:
        a1, b1 = _held(a, b, (b + b0) / 2, (a + a0) / 2, h)
    else:
        a1, b1 = _held(a, b, b + (b - before[1]) / 2, a + (a - before[0]) / 2, h)
    return abs(a1 - a0), abs(b1 - b0)


def _flow(h):
    """expm(M h) of y' = M y, M = [[-1/tA, kA/tA], [kB/tB, -1/tB]]."""
    (ka, ta, _), (kb, tb, _) = A, B
    return expm(np.array([[-1 / ta, ka / ta], [kb / tb, -1 / tb]]) * h)


@pytest.mark.parametrize("method", ["midpoint", "extrapolated"])
def test_estimate_equals_the_hand_formula_and_tracks_the_true_local_error(pair, method):
    h, T = 0.02, 1.0
    with CoSimSystem(pair) as s:
        res = s.simulate(T, h, record=["A.y", "B.y"], progress=False, estimate=method)
    rows = np.array(res["rows"])
    # the run is the ZOH map (closed form), to rounding
    a, b, est, true, before = A[2], B[2], [], [], None
    for k in range(1, len(rows)):
        a_prev, b_prev = a, b
        a, b = _zoh(a_prev, b_prev, h)
        assert rows[k, 1:] == pytest.approx([a, b], rel=1e-13, abs=1e-15)
        est.append(_hand_estimate(a_prev, b_prev, h, before))
        before = (a_prev, b_prev) if method == "extrapolated" else None
        exact = _flow(h) @ [a_prev, b_prev]
        true.append((abs(a - exact[0]), abs(b - exact[1])))
    est, true = np.array(est), np.array(true)
    for j, name in enumerate(["A.y", "B.y"]):
        e = res["error_estimate"][name]
        k = int(np.argmax(est[:, j]))
        assert e["max"] == pytest.approx(est[k, j], rel=1e-9)
        assert e["time_s"] == pytest.approx(rows[k + 1, 0], abs=1e-12)
        assert e["unit"] == "m/s"
        # the estimate is the local coupling error to leading order: within 10 % of the
        # exact flow's local error (expm), at h / tau = 0.04..0.1
        assert e["max"] == pytest.approx(true[:, j].max(), rel=0.10)
    scaled = max(r["max_scaled"] for r in res["error_estimate"].values())
    assert res["max_error_estimate"] == scaled
    assert res["steps_accepted"] == 50 and res["steps_rejected"] == 0


def test_estimate_is_second_order_in_the_step(pair):
    """The local ZOH coupling error is O(h^2): halving h quarters the largest estimate."""
    got = []
    for h in (0.02, 0.01, 0.005):
        with CoSimSystem(pair) as s:
            got.append(s.simulate(0.2, h, record=["A.y"], progress=False)["max_error_estimate"])
    assert got[0] / got[1] == pytest.approx(4.0, rel=0.1)
    assert got[1] / got[2] == pytest.approx(4.0, rel=0.05)


def test_the_estimate_does_not_perturb_the_run(pair):
    runs = []
    for estimate in (False, "midpoint", "extrapolated"):
        with CoSimSystem(pair) as s:
            runs.append(s.simulate(0.5, 0.01, record=["A.y", "B.y", "A.e"], progress=False,
                                   estimate=estimate))  # fmt: skip
    assert runs[0]["rows"] == runs[1]["rows"] == runs[2]["rows"]  # bit for bit
    assert runs[0]["max_error_estimate"] is None and runs[1]["max_error_estimate"] > 0
    assert runs[2]["max_error_estimate"] > 0


def _replay(s, get, accepted, run_rows) -> list:
    """The rows of a fresh run of the accepted steps (t, h), each step's end time set to
    its row's time as the controlled run records it."""
    rows = [[s.time, *get()]]
    for (t, h), row in zip(accepted, run_rows[1:], strict=True):
        assert s.time == t
        s.step(h)
        s.time = row[0]
        rows.append([s.time, *get()])
    return rows


def test_rollback_restores_the_states_bit_for_bit(pair):
    """A controlled run with rejections equals a fresh run of its accepted steps."""
    with CoSimSystem(pair) as s:
        s.step_history = []
        res = s.simulate(1.0, 0.2, record=["A.y", "B.y"], progress=False, tolerance=1e-2)
        tried = s.step_history
    assert res["steps_rejected"] >= 1 and res["steps_rejected"] == sum(not a for *_, a in tried)
    accepted = [(t, h) for t, h, _, ok in tried if ok]
    assert len(accepted) == res["steps_accepted"] == len(res["rows"]) - 1
    assert all(e <= 1e-2 * h / 1.0 for _, h, e, ok in tried if ok)  # error per unit step
    assert all(e > 1e-2 * h / 1.0 for _, h, e, ok in tried if not ok)
    with CoSimSystem(pair) as s:
        s.initialize()
        s.exit_initialization()
        rows = _replay(s, s.vr_getter(["A.y", "B.y"]), accepted, res["rows"])
    assert rows == res["rows"]  # bit for bit
    assert res["rows"][-1][0] == 1.0


def _global_error(res) -> float:
    """The largest error of a run's rows against the exact flow expm(M t) y0."""
    (ka, ta, _), (kb, tb, _) = A, B
    m = np.array([[-1 / ta, ka / ta], [kb / tb, -1 / tb]])
    return max(np.abs(expm(m * t) @ [A[2], B[2]] - y).max() for t, *y in res["rows"])


def test_controlled_run_bounds_its_error_and_beats_the_fixed_step(pair):
    """The tolerance bounds each step's error per unit step (err <= tol h / 1 s), so the
    local errors add up to at most tol per second: the global error of the first 1 s is
    below tol (the flow of y' = M y does not expand them: both eigenvalues of M negative,
    its 2-norm below 1 here; |y| < 1, so the floor, 1 m/s, is the scale). The controlled
    run is closer to the exact flow than a fixed-step run of as many steps or more."""
    tol = 1e-2  # 131 steps (1e-4 takes some 10^4: the coupling is first order)
    rec = dict(record=["A.y", "B.y"], progress=False)
    with CoSimSystem(pair) as s:
        res = s.simulate(1.0, 0.01, tolerance=tol, min_step=1e-5, max_step=0.1, **rec)
    assert max(np.linalg.norm(_flow(t), 2) for t in np.linspace(0, 1, 101)) <= 1.0 + 1e-12
    assert max(abs(v) for row in res["rows"] for v in row[1:]) <= 1.0
    worst = _global_error(res)
    assert worst <= res["error_estimate_sum"] <= tol * 1.0 and res["max_error_per_s"] <= tol
    assert res["steps_at_min_step_over_tolerance"] == 0
    assert 1e-5 <= res["step_min_s"] < res["step_max_s"] <= 0.1
    n = res["steps_accepted"]
    with CoSimSystem(pair) as s:
        fixed = s.simulate(1.0, 1.0 / (n + 10 - n % 10), **rec)
    assert fixed["steps_accepted"] >= n and _global_error(fixed) > 1.5 * worst


def test_output_grid_interpolates_the_accepted_points_linearly(pair):
    kw = dict(record=["A.y", "B.y"], progress=False, tolerance=1e-2)
    with CoSimSystem(pair) as s:
        free = np.array(s.simulate(1.0, 0.01, **kw)["rows"])
    with CoSimSystem(pair) as s:
        grid = np.array(s.simulate(1.0, 0.01, output_grid=0.05, **kw)["rows"])
    assert grid[:, 0] == pytest.approx(np.arange(21) * 0.05, abs=1e-12)
    for j in (1, 2):
        assert grid[:, j] == pytest.approx(np.interp(grid[:, 0], free[:, 0], free[:, j]), abs=1e-14)


def test_loop_iterated_to_the_closed_form_lagged_not(lag_fmu, tmp_path):
    def run(a, b, loops):
        d = lag_pair(tmp_path / f"{a[0]}{b[0]}{loops}", lag_fmu, a, b, out="e")
        with CoSimSystem(d) as s:
            res = s.simulate(0.2, 0.01, record=["A.u", "A.y", "B.y"], progress=False,
                             loops=loops)  # fmt: skip
        worst = max(abs(ua - (b[0] * ya + yb) / (a[0] * b[0] - 1)) for _, ua, ya, yb in res["rows"])
        return worst, res["loops"]

    # k_A k_B = 2.25: the fixed point diverges (gain 2.25 a sweep): Newton solves it
    worst, loops = run((1.5, 0.5, 0.2), (1.5, 0.2, -0.1), "iterate")
    assert worst < 1e-12 and loops["newton_solves"] >= 1 and loops["final_residual_max"] <= 1e-12
    # k_A k_B = 0.25: a contraction, the fixed point alone
    worst, loops = run((0.5, 0.5, 1.0), (0.5, 0.2, -0.5), "iterate")
    assert worst < 1e-12 and loops["newton_solves"] == 0 and loops["iterations_max"] > 2
    worst, loops = run((0.5, 0.5, 1.0), (0.5, 0.2, -0.5), "lag")
    assert worst > 1e-4 and loops["mode"] == "lag" and loops["iterations_max"] == 1
    assert loops["final_residual_max"] > 1e-4


def _no_state_fmu(fmu: Path, out: Path) -> Path:
    """The lag FMU saying canGetAndSetFMUstate="false" (a third-party FMU's declaration)."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                assert 'canGetAndSetFMUstate="true"' in text
                data = text.replace('canGetAndSetFMUstate="true"',
                                    'canGetAndSetFMUstate="false"').encode()  # fmt: skip
            dst.writestr(item, data)
    return out


def test_an_fmu_without_state_falls_back_to_fixed_steps(lag_fmu, tmp_path):
    d = lag_pair(tmp_path / "ssp", _no_state_fmu(lag_fmu, tmp_path / "FtvTestLag.fmu"))
    said = []
    with CoSimSystem(d, log=said.append) as s:
        res = s.simulate(0.1, 0.01, progress=False, tolerance=1e-4)
    warned = [m for m in said if "canGetAndSetFMUstate" in m]
    assert warned and "'A' (FtvTestLag.fmu)" in warned[0] and "fixed steps of 0.01 s" in warned[0]
    assert res["steps_accepted"] == 10 and res["max_error_estimate"] is None
    assert res["error_estimate"] == {} and not res["step_control"]


@pytest.mark.parametrize(
    "args, said",
    [
        (["--tolerance", "0"], "--tolerance 0: give a positive, finite number"),
        (["--tolerance", "nan"], "--tolerance nan: give a positive, finite number"),
        (["--tolerance", "1e-4", "--min-step", "0"], "--min-step 0: give a positive"),
        (
            ["--tolerance", "1e-4", "--min-step", "0.1", "--max-step", "0.01"],
            "--min-step 0.1 s is above --max-step 0.01 s",
        ),  # fmt: skip
        (["--min-step", "0.001"], "--min-step/--max-step bound the controlled step"),
        (["--tolerance", "1e-4", "--no-error-estimate"], "--tolerance needs the error"),
        (["--output-grid", "-1"], "--output-grid -1: give a positive"),
        (["--output-grid", "0.3"], "--output-grid 0.3 s does not divide the run from 0 s to 1 s"),
    ],
)
def test_bad_options_are_refused_by_the_command_line(pair, tmp_path, args, said):
    p = run_ftv("simulate", pair, "--out", tmp_path / "r.csv", *args)
    assert p.returncode == 2, p.stderr
    assert said in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "r.csv").exists()


def test_command_line_reports_the_error_and_warns_above_the_tolerance(pair, tmp_path):
    import json

    p = run_ftv("simulate", pair, "--out", tmp_path / "r.csv", "--json", "--step", "0.1",
                "--stop-time", "1")  # fmt: skip
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert res["max_error_estimate"] > 1e-3 and res["steps_accepted"] == 10
    assert res["error_estimate_sum"] > 1e-3 * 1.0 and res["error_over_warn_tolerance"]
    # one rule, stated with the figures it compares: the mean error per second (the sum
    # over the 1 s run) against the threshold; the largest of one step printed beside it
    assert res["mean_error_per_s"] == pytest.approx(res["error_estimate_sum"] / 1.0, rel=1e-12)
    assert res["error_tolerance"] is None and res["warn_error_per_s"] == 1e-3
    assert res["max_error_per_s"] >= res["mean_error_per_s"]
    said = f"ftv: warning: estimated coupling error {res['mean_error_per_s']:.3g} per second"
    assert said in p.stderr and "above the warning threshold 0.001 per second" in p.stderr
    assert f"{res['max_error_per_s']:.3g} per second (max_error_per_s)" in p.stderr
    meta = json.loads((tmp_path / "r.csv.meta.json").read_text())
    assert meta["max_error_estimate"] == res["max_error_estimate"]
    assert meta["error_estimate"]["A.y"] == res["error_estimate"]["A.y"]
    p = run_ftv("simulate", pair, "--out", tmp_path / "r2.csv", "--json", "--tolerance", "1e-2",
                "--stop-time", "1")  # fmt: skip
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert res["max_error_per_s"] <= 1e-2 and res["steps_accepted"] > 10
    assert res["error_tolerance"] == res["warn_error_per_s"] == 1e-2
    assert res["mean_error_per_s"] <= res["max_error_per_s"]
    assert not res["error_over_warn_tolerance"]
    assert "warning" not in p.stderr
    meta = json.loads((tmp_path / "r2.csv.meta.json").read_text())
    assert meta["steps"] == meta["steps_accepted"] == res["steps_accepted"]  # not null


def test_a_first_step_outside_min_max_is_clipped_with_a_note(pair, tmp_path):
    """--step above --max-step (or below --min-step) starts the run at the bound, as
    integrators clip their first step, and says so (stderr, the JSON's notes)."""
    import json

    for flags, h0, side in (
        (["--max-step", "0.01"], 0.01, "above --max-step 0.01 s"),
        (["--min-step", "0.02"], 0.02, "below --min-step 0.02 s"),
    ):
        p = run_ftv("simulate", pair, "--out", tmp_path / f"{h0}.csv", "--json", "--step",
                    "0.1" if h0 == 0.01 else "0.001", "--tolerance", "1e-2", *flags)  # fmt: skip
        assert p.returncode == 0, p.stderr
        res = json.loads(p.stdout)
        assert "ftv: warning: --step" in p.stderr and side in p.stderr, p.stderr
        assert f"the run starts with a step of {h0:g} s" in res["notes"][0]
        if h0 == 0.01:
            assert res["step_max_s"] <= 0.01
    with CoSimSystem(pair) as s:
        s.step_history = []
        s.simulate(1.0, 0.001, record=["A.y"], progress=False, tolerance=1e-2, min_step=0.02)
        assert s.step_history[0][1] == 0.02


def test_the_output_grid_and_fixed_steps_are_on_their_decimal_times(pair, tmp_path):
    """Row k of --output-grid 0.025 (and of --step 0.025) is at k/40 s, correctly rounded
    (Fraction arithmetic; tolerance 0): k * 0.025 in floating point gives
    4.9750000000000005 for k = 199."""
    from fractions import Fraction

    for flags in (["--tolerance", "1e-2", "--output-grid", "0.025"], ["--step", "0.025"]):
        out = tmp_path / f"{flags[0][2:]}.csv"
        p = run_ftv("simulate", pair, "--out", out, "--stop-time", "5", *flags)
        assert p.returncode == 0, p.stderr
        times = np.genfromtxt(out, delimiter=",", skip_header=1)[:, 0]
        assert len(times) == 201
        assert all(t == float(Fraction(k, 40)) for k, t in enumerate(times)), times
    assert 199 * 0.025 != float(Fraction(199, 40))  # what the exact sum avoids


def test_the_real_time_factor_is_printed_to_three_digits(pair, tmp_path):
    import re

    p = run_ftv("simulate", pair, "--out", tmp_path / "r.csv", "--step", "0.001")
    assert p.returncode == 0, p.stderr
    m = re.search(r"in ([0-9.]+) s wall \(real-time factor ([0-9.e+]+)\)", p.stdout)
    wall, factor = float(m[1]), float(m[2])
    assert wall >= 0.005, p.stdout  # (1000 steps: the bounds below are then within 10 %)
    # 1 s simulated: the factor is 1 / wall, wall printed to 1 ms
    assert 1.0 / (wall + 0.0005) <= factor * (1 + 5e-3) and factor <= 1.0 / (wall - 0.0005) * 1.005


def test_python_api_runs_the_same_options_and_names_its_arguments(pair):
    import ftv

    with ftv.open_system(pair) as s:
        df = s.simulate(stop_time=1.0, step="10 ms", record=["A.y", "B.y"], tolerance=1e-2,
                        min_step="0.1 ms", output_grid="50 ms")  # fmt: skip
        run = df.attrs["run"]
        assert len(df) == 21 and run["step_control"] and run["max_error_per_s"] <= 1e-2
        assert set(run["error_estimate"]) == {"A.y", "B.y"} and run["steps_accepted"] > 20
        for kw, said in (
            ({"tolerance": 0.0}, "tolerance = 0.0: give a positive, finite number"),
            (
                {"tolerance": 1e-4, "min_step": 0.1, "max_step": 0.01},
                "min_step = 0.1 s is above max_step 0.01 s",
            ),  # fmt: skip
            ({"loops": "solve"}, "loops = 'solve': choose 'iterate' or 'lag'"),
        ):
            with pytest.raises(ValueError, match=said):
                s.simulate(duration=0.1, **kw)


def test_python_api_warns_as_the_command_line_does(pair):
    """A fixed-step run over the warning threshold (the CLI's test above) warns with
    CouplingErrorWarning, in the API's words (step, tolerance: no flags); a run within it
    does not."""
    import warnings

    import ftv
    from ftv.master.stepping import CouplingErrorWarning

    with ftv.open_system(pair) as s, pytest.warns(CouplingErrorWarning) as caught:
        df = s.simulate(duration=1.0, step=0.1, record=["A.y", "B.y"])
    run = df.attrs["run"]
    assert run["error_over_warn_tolerance"] and run["mean_error_per_s"] > 1e-3
    said = str(caught[0].message)
    assert f"estimated coupling error {run['mean_error_per_s']:.3g} per second" in said
    assert "give a smaller step, or tolerance" in said and "--" not in said
    with ftv.open_system(pair) as s, warnings.catch_warnings():
        warnings.simplefilter("error", CouplingErrorWarning)
        run = s.simulate(duration=1.0, step=0.001, record=["A.y"]).attrs["run"]
    assert not run["error_over_warn_tolerance"] and run["mean_error_per_s"] <= 1e-3


def test_the_error_estimate_units_are_the_result_header_units(ssp_default):
    """Every output's estimate carries its unit as the CSV header writes it (pint syntax:
    m/s**2, N*m), and pint reads each."""
    from ftv.units import header_unit, pint_registry

    with CoSimSystem(ssp_default) as s:
        res = s.simulate(0.05, 0.01, progress=False)
        units = dict(s.output_names())
    est = res["error_estimate"]
    assert {e["unit"] for e in est.values()} >= {"m/s**2", "rad/s**2", "N*m"}
    for name, e in est.items():
        assert e["unit"] == header_unit(units[name])
        pint_registry().Unit(e["unit"])  # raises if pint cannot read it


def test_a_controlled_run_stops_at_max_rows_keeping_its_rows(pair, tmp_path):
    out = tmp_path / "r.csv"
    p = run_ftv("simulate", pair, "--out", out, "--tolerance", "1e-3", "--max-rows", "20")
    assert p.returncode == 1, p.stderr
    assert "more than --max-rows 20" in p.stderr and "Traceback" not in p.stderr
    kept = (tmp_path / "r.csv.partial").read_text().splitlines()
    assert len(kept) == 1 + 21 and not out.exists()  # the header, the 21 rows computed


def test_steps_at_min_step_over_the_tolerance_are_kept_counted_and_told(pair):
    from ftv.master.stepping import warnings

    with CoSimSystem(pair) as s:
        s.step_history = []
        res = s.simulate(0.2, 0.01, record=["A.y", "B.y"], progress=False, tolerance=1e-6,
                         min_step=0.01, max_step=0.01)  # fmt: skip
    # every step is at the smallest step and over the tolerance: accepted, none rejected
    over = sum(e > 1e-6 * h for _, h, e, _ in s.step_history)
    assert res["steps_at_min_step_over_tolerance"] == over == 20 == res["steps_accepted"]
    assert res["steps_rejected"] == 0 and res["max_error_per_s"] > 1e-6
    said = warnings(res)
    assert any("20 steps at --min-step kept an estimated error per second above --tolerance "
               "1e-06" in w for w in said)  # fmt: skip


def test_rollback_on_the_composed_system_is_bit_for_bit(ssp_default):
    """The CTAT (six Python-backed FMUs, an algebraic loop) kicked in pitch rate: a
    controlled run with rejections equals a fresh run of its accepted steps. (Ordered by
    the graph per component: since issue 30 the graph per variable has no loop after a
    step.)"""
    from ftv.master.graph import mode_orders

    def start(s):
        s._orders = mode_orders(s.components, by="component")
        s._use("step")
        s.initialize()
        s.set("airframe.q_0", 0.05)

    with CoSimSystem(ssp_default) as s:
        start(s)
        s.step_history = []
        res = s.simulate(0.5, 0.05, progress=False, initialized=True, tolerance=1e-2)
        accepted = [(t, h) for t, h, _, ok in s.step_history if ok]
    assert res["steps_rejected"] >= 1 and res["loops"]["solves"] > 0
    with CoSimSystem(ssp_default) as s:
        start(s)
        s.exit_initialization()
        rows = _replay(s, s.recorder(res["names"]), accepted, res["rows"])
    assert rows == res["rows"]  # bit for bit, every output


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_estimate_does_not_perturb_the_composed_system(ssp_default, algorithm):
    runs = []
    for estimate in (False, "extrapolated", "midpoint"):
        with CoSimSystem(ssp_default, algorithm=algorithm) as s:
            s.initialize()
            s.set("airframe.q_0", 0.05)
            runs.append(s.simulate(0.3, 0.01, progress=False, initialized=True,
                                   estimate=estimate))  # fmt: skip
    assert runs[0]["rows"] == runs[1]["rows"] == runs[2]["rows"]  # bit for bit
    assert runs[1]["max_error_estimate"] > 0 and runs[2]["max_error_estimate"] > 0


def test_an_extrapolated_input_stays_in_its_declared_range(lag_fmu, tmp_path):
    """B.y rises fast to 99.9 m/s (10 x A.y), A.u = B.y is declared in [-100, 100] m/s:
    at t = 0.05 s the line through 0 and 91.7 m/s gives 137.5 m/s at the middle of the
    next step, which the lag refuses (fmi2Error); the re-take holds it at 100 m/s, the
    run goes on and equals the run without estimate."""
    d = lag_pair(tmp_path / "ssp", lag_fmu, a=(0.0, 100.0, 9.99), b=(10.0, 0.02, 0.0))
    runs = []
    for estimate in (False, "extrapolated"):
        with CoSimSystem(d, log=lambda m: None) as s:
            runs.append(s.simulate(0.3, 0.05, record=["A.u", "B.y"], progress=False,
                                   estimate=estimate))  # fmt: skip
    assert runs[0]["rows"] == runs[1]["rows"]
    b = [row[2] for row in runs[0]["rows"]]
    assert b[1] + (b[1] - b[0]) / 2 == pytest.approx(137.55, abs=0.01) and max(b) < 100.0


def test_the_re_take_s_warnings_are_not_the_run_s(lag_fmu, tmp_path, caplog):
    """The lag warns on an input above 50 m/s. B.y rises to 49.95 m/s (5 x A.y): the
    extrapolated re-take holds A.u above 50 m/s (the line through 0 and 45.9 m/s gives
    68.8 m/s), the run never does; the FMU's warning of the re-take is not passed on."""
    d = lag_pair(tmp_path / "ssp", lag_fmu, a=(0.0, 100.0, 9.99), b=(5.0, 0.02, 0.0))
    said = []
    with caplog.at_level("DEBUG", logger="ftv.master"), CoSimSystem(d, log=said.append) as s:
        res = s.simulate(0.3, 0.05, record=["A.u"], progress=False)
    assert max(row[1] for row in res["rows"]) < 50.0
    assert any("above 50" in r.getMessage() for r in caplog.records)  # the re-take's
    assert not [m for m in said if "above 50" in m], said


def test_an_interrupted_re_take_leaves_the_system_where_the_run_is(pair, monkeypatch):
    """Ctrl-C inside the 5th re-take (after its FMU steps): the FMU states of the run's
    last point are back, so going on by hand gives a fresh run's numbers bit for bit."""
    from ftv.master import stepping

    real, calls = stepping.Run._held_step, []

    def interrupted(self, *args):
        calls.append(1)
        out = real(self, *args)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return out

    monkeypatch.setattr(stepping.Run, "_held_step", interrupted)
    with CoSimSystem(pair) as s:
        with pytest.raises(KeyboardInterrupt):
            s.simulate(0.2, 0.01, record=["A.y", "B.y"], progress=False)
        t = s.time
        get = s.vr_getter(["A.y", "B.y"])
        s.step(0.01)
        after = [s.time, *get()]
    with CoSimSystem(pair) as s:
        fresh = s.simulate(0.2, 0.01, record=["A.y", "B.y"], progress=False, estimate=False)
    k = round(t / 0.01)
    assert k == 4 and after[1:] == fresh["rows"][k + 1][1:]  # bit for bit
