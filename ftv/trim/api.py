"""Trim the composed FMU system: one call per phase, results as plain dicts for JSON,
tables and reports (SI inside; degrees and percent in the report, as named)."""

from __future__ import annotations

import math

from . import phases
from .solver import TrimResult, TrimSolver


def plant_for(system):
    """The FMUPlant of a CoSimSystem (created once, kept on the system); a system that
    has stepped is reset to initialization mode first."""
    plant = getattr(system, "_trim_plant", None)
    if system.mode == "stepping":
        system.reset()
        plant = None
    if plant is None:
        from ..master.plant import FMUPlant

        plant = FMUPlant(system)
        system._trim_plant = plant
    return plant


def solve(system, spec, tol: float = 1e-10, warm: bool = True) -> TrimResult:
    """Trim ``spec`` on the system's FMUs. With ``warm``, a trim of the same form as an
    earlier feasible one on this system starts from that one's solution and Jacobian (a
    sweep over nearby conditions then takes a few plant evaluations per point)."""
    plant = plant_for(system)
    key = (spec.phase, tuple(spec.free), tuple(spec.residuals))
    cache = plant.__dict__.setdefault("_warm", {})
    res = TrimSolver(plant, tol=tol).solve(spec, warm=cache.get(key) if warm else None)
    if res.feasible:
        cache[key] = res
    return res


def clear_warm_start(system) -> None:
    """Forget the trims a system keeps as warm starts (results then depend on the point
    alone, not on what was trimmed before; studies do this per chunk)."""
    plant = getattr(system, "_trim_plant", None)
    if plant is not None:
        plant.__dict__.pop("_warm", None)


def trim_phase(
    system,
    phase: str,
    V: float,
    h: float = 0.0,
    gamma: float = 0.0,
    bank: float = 0.0,
    pitch_rate: float = math.radians(2.0),
    throttle: float | None = None,
    warm: bool = True,
) -> TrimResult:
    """Trim one of the seed's phases (SI inputs). ``warm=False``: start cold (from the
    phase's first guess), whatever was trimmed before on this system."""
    if phase == "cruise":
        spec = phases.cruise(V, h)
    elif phase == "transition":
        spec = phases.transition(V, gamma, h)
    elif phase == "pullup":
        if throttle is None:
            cr = solve(system, phases.cruise(V, h), warm=warm)
            if not cr.feasible:
                cr.phase = "pullup"
                cr.message = f"the cruise trim that gives the pull-up thrust failed: {cr.message}"
                return cr
            throttle = cr.controls["throttle_L"]
        spec = phases.pullup(V, throttle, pitch_rate, h)
    elif phase == "turn":
        spec = phases.turn(V, bank, h)
    else:
        raise ValueError(f"phase {phase!r} unknown; choose from {phases.PHASES}")
    return solve(system, spec, warm=warm)


def check_flight(
    system,
    res: TrimResult,
    duration: float,
    step: float = 0.01,
    out=None,
    record: list[str] | None = None,
    progress: bool = False,
) -> dict:
    """Fly the composed system open-loop from a trim point (the seed's check runs):
    the trim's state and controls are applied in initialization mode, then the system
    steps for ``duration`` s. Returns the master's result dict (rows, names, ...)."""
    plant = plant_for(system)
    plant.evaluate(res.state, res.controls)
    return system.simulate(
        system.time + duration, step, out=out, record=record, progress=progress, initialized=True
    )


def trim_custom(system, V, h, free, residuals, fixed) -> TrimResult:
    from ..core.models.kinematics import FlightCondition
    from .solver import CONTROL_NAMES

    fc = FlightCondition(V=V, h=h)
    controls = {}
    for k, v in fixed.items():
        if k in CONTROL_NAMES:
            controls[k] = v
        elif hasattr(fc, k):
            setattr(fc, k, v)
        else:
            raise ValueError(f"--fix {k}: not a flight-condition variable or control")
    return solve(system, phases.custom(fc, free, residuals, controls))


def report(res: TrimResult) -> dict:
    """The trim as a JSON-ready dict (degrees, percent and SI, as the keys say)."""
    o = res.outputs
    c = res.controls
    d = phases.derived(res) if res.converged else {}
    fc = res.condition
    deg = math.degrees

    def pct(x):
        return 100.0 * x

    rep = {
        "phase": res.phase,
        "feasible": res.feasible,
        "limiting": res.limiting,
        "message": res.message,
        "V_m_s": fc.V,
        "altitude_m": fc.h,
        "gamma_deg": deg(fc.gamma),
        "bank_deg": deg(fc.mu),
        "alpha_deg": deg(fc.alpha),
        "beta_deg": deg(fc.beta),
        "theta_deg": deg(res.state[7]),
        "phi_deg": deg(res.state[6]),
        "thrust_N": [o.get("thrust_L_N", math.nan), o.get("thrust_R_N", math.nan)],
        "tv_pitch_left_deg": deg(o.get("alpha_T_L_rad", math.nan)),
        "tv_pitch_right_deg": deg(o.get("alpha_T_R_rad", math.nan)),
        "tv_yaw_deg": deg(o.get("beta_T_rad", math.nan)),
        "secondary_flow_pct": [
            pct(o.get("ms_total_L", math.nan)),
            pct(o.get("ms_total_R", math.nan)),
        ],
        "secondary_flow_kg_s": [o.get("mdot_s_L_kg_s", math.nan), o.get("mdot_s_R_kg_s", math.nan)],
        "primary_flow_kg_s": [o.get("mdot_p_L_kg_s", math.nan), o.get("mdot_p_R_kg_s", math.nan)],
        # per engine, so that anyone can check the balance: compressor = primary jet - fuel
        # + bled; bled = bleed fraction x compressor = the secondary flow when it is bled
        "compressor_flow_kg_s": [o.get(f"mdot_c_{s}_kg_s", math.nan) for s in "LR"],
        "bled_flow_kg_s": [o.get(f"mdot_bleed_{s}_kg_s", math.nan) for s in "LR"],
        "engine_fuel_flow_kg_s": [o.get(f"fuel_flow_{s}_kg_s", math.nan) for s in "LR"],
        "bleed_fraction_pct": [pct(o.get(f"bleed_fraction_{s}", math.nan)) for s in "LR"],
        "ms_command": [c["ms_pitch_L"], c["ms_pitch_R"], c["ms_yaw"]],
        "throttle": [c["throttle_L"], c["throttle_R"]],
        "fuel_flow_kg_s": o.get("fuel_flow_kg_s", math.nan),
        "thrust_factor": [o.get("thrust_factor_L", math.nan), o.get("thrust_factor_R", math.nan)],
        "supply_power_W": o.get("supply_power_W", math.nan),
        "radius_m": d.get("radius_m"),
        "turn_rate_deg_s": deg(d["turn_rate_rad_s"]) if "turn_rate_rad_s" in d else None,
        "pitch_rate_deg_s": deg(fc.pitch_rate),
        "V_dot_m_s2": d.get("V_dot_m_s2"),
        "max_residual": res.max_residual,
        "plant_errors": res.plant_errors,
        "verified": res.verified,
        "iterations": res.iterations,
        "evaluations": res.evaluations,
        "wall_s": res.wall_s,
    }
    return rep


def format_report(rep: dict) -> str:
    """A human-readable summary of a trim report."""
    if not rep["feasible"]:
        return (
            f"{rep['phase']} at V = {rep['V_m_s']:.2f} m/s: NOT TRIMMABLE - limiting: "
            f"{rep['limiting']}: {rep['message']}"
        )
    lines = [
        f"{rep['phase']} trim at V = {rep['V_m_s']:.2f} m/s ({3.6 * rep['V_m_s']:.1f} km/h), "
        f"h = {rep['altitude_m']:.0f} m",
        f"  alpha = {rep['alpha_deg']:.3f} deg, beta = {rep['beta_deg']:.3f} deg, "
        f"theta = {rep['theta_deg']:.3f} deg, phi = {rep['phi_deg']:.3f} deg",
        f"  thrust = {rep['thrust_N'][0]:.2f} / {rep['thrust_N'][1]:.2f} N (L/R), throttle = "
        f"{rep['throttle'][0]:.4f} / {rep['throttle'][1]:.4f}",
        f"  thrust vector: pitch {rep['tv_pitch_left_deg']:.3f} / {rep['tv_pitch_right_deg']:.3f}"
        f" deg (L/R), yaw {rep['tv_yaw_deg']:.3f} deg",
        f"  secondary flow = {rep['secondary_flow_pct'][0]:.3f} / "
        f"{rep['secondary_flow_pct'][1]:.3f} % of primary "
        f"({rep['secondary_flow_kg_s'][0]:.4f} / {rep['secondary_flow_kg_s'][1]:.4f} kg/s)",
        f"  fuel flow = {rep['fuel_flow_kg_s'] * 60e3:.1f} g/min",
    ]
    if rep.get("radius_m") is not None:
        lines.append(f"  radius = {rep['radius_m']:.2f} m")
    if rep.get("turn_rate_deg_s") is not None:
        lines.append(f"  turn rate = {rep['turn_rate_deg_s']:.4f} deg/s")
    if rep["phase"] == "pullup":
        lines.append(f"  along-path acceleration = {rep['V_dot_m_s2']:.4f} m/s2")
    lines.append(
        f"  max residual = {rep['max_residual']:.2e}, {rep['iterations']} iterations, "
        f"{rep['evaluations']} evaluations, {1e3 * rep['wall_s']:.1f} ms"
    )
    return "\n".join(lines)
