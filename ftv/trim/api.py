"""Trim the composed FMU system: one call per phase, results as plain dicts for JSON,
tables and reports (SI inside; degrees and percent in the report, as named).

Each function takes a ``CoSimSystem`` or a ``TrimSession``; a system's trims share its
session (:func:`ftv.trim.session.session_for`): plant, warm starts, counters.
"""

from __future__ import annotations

import math
from pathlib import Path

from . import phases
from .secondary_jet import jet_data, secondary_jet
from .session import session_for
from .solver import TOLERANCE, TrimResult
from .system_plant import FMUPlant


def plant_for(system) -> FMUPlant:
    """The trim plant of a system (or session): made once per session; a system that has
    stepped is reset to initialization mode first (``TrimSession.plant``)."""
    return session_for(system).plant


def solve(system, spec, tol: float = TOLERANCE, warm: bool = True) -> TrimResult:
    """Trim ``spec`` on the system's FMUs (``TrimSession.solve``): with ``warm``, from the
    last feasible trim of the same form of the system's session."""
    session = session_for(system)
    return _with_jet_data(session, session.solve(spec, tol=tol, warm=warm))


def _with_jet_data(session, res: TrimResult) -> TrimResult:
    """``res`` with the data of its secondary-jet figure (``TrimResult.jet_data``: the
    system's FMUs' vehicle records as the system is set now, or why there are none)."""
    res.jet_data = jet_data(session.system)
    return res


def clear_warm_start(system) -> None:
    """Forget the trims a system's session keeps as warm starts (results then depend on
    the point alone, not on what was trimmed before; studies do this per chunk)."""
    session_for(system).clear_warm_starts()


def trim_phase(system, phase: str, V: float, **conditions) -> TrimResult:
    """Trim one of the seed's phases (SI inputs: ``TrimSession.trim_phase``) on a system
    or a session. ``warm=False``: start cold, whatever was trimmed before."""
    session = session_for(system)
    return _with_jet_data(session, session.trim_phase(phase, V, **conditions))


def trim_min_air(system, phase: str, V: float, objective: str = "secondary-air", **conditions):
    """The minimum-air trim of a phase (``TrimSession.trim_min_air``): a ``MinAirResult``
    (its ``result`` the trim, ``plain`` the plain trim, every combination of slot states)."""
    session = session_for(system)
    m = session.trim_min_air(phase, V, objective, **conditions)
    for res in (m.result, m.plain):
        if res is not None:
            _with_jet_data(session, res)
    return m


def report_min_air(m, variant: dict | None = None) -> dict:
    """A minimum-air trim as a JSON-ready dict: the trim report's keys (:func:`report`) of
    the minimum-air trim, and beside them the objective, the plain trim's air, the air
    saved, the combination chosen, the active constraints and every combination."""
    from .min_air import report_keys

    return {**report(m.result, variant), **report_keys(m)}


def check_flight(system, res: TrimResult, duration: float, step: float = 0.01, **kw) -> dict:
    """Fly the system open-loop from a trim point (``TrimSession.check_flight``)."""
    return session_for(system).check_flight(res, duration, step, **kw)


def trim_custom(system, V, h, free, residuals, fixed) -> TrimResult:
    """A custom trim (``TrimSession.trim_custom``)."""
    session = session_for(system)
    return _with_jet_data(session, session.trim_custom(V, h, free, residuals, fixed))


def variant_of(system) -> dict:
    """The variant a system runs and what it assumes, as loaded: ``{"name", "summary",
    "conventions": {instance: {"option", "model", "label", "description"}}}`` from the
    system catalog (ftv/data/ctat/system.toml [options], ``SystemCatalog.conventions``).
    A component whose FMU is another option's model (a ``--swap``) counts as that option,
    one that is no option's is named as swapped in, and a ``--set`` on it is named; the
    summary line then says it was changed and leaves out the variant's note. A variant
    the catalog does not have: conventions None, and the summary says so."""
    from ..ssp.system import SYSTEM

    name = system.variant or SYSTEM.variant_named(system.structure.name) or "default"
    try:
        conv = SYSTEM.conventions(name)
    except KeyError:
        unknown = "not a variant of the system catalog: what it assumes is unknown"
        return {"name": name, "summary": unknown, "conventions": None}
    changed = False
    for inst, c in conv.items():
        if inst not in system.index:  # replaced (closed loop)
            continue
        model = system.components[system.index[inst]].md.modelName
        if model != c["model"]:  # swapped: another option's FMU, or a user's
            changed = True
            file = Path(system.fmu_files[inst]).name
            opts = SYSTEM.options.get(inst, {})
            opt = next((o for o, (m, _) in opts.items() if m == model), None)
            c.update(option=opt, model=model, swapped=file, label=opts[opt][1] if opt else model)
            c["description"] = (
                SYSTEM.option_descriptions[inst][opt] if opt else f"{file} swapped in for {inst}"
            )
        sets = [f"{k}={v}" for k, v in system.overrides.items() if k.split(".", 1)[0] == inst]
        if sets:
            changed = True
            c["set"] = sets
            c["description"] = f"{c['description'] or c['label']} (--set {', '.join(sets)})"
    summary = SYSTEM.variant_line(name, conv if changed else None)
    if changed:
        summary = f"changed by --swap/--set: {summary}"
    return {"name": name, "summary": summary, "conventions": conv}


def report(res: TrimResult, variant: dict | None = None) -> dict:
    """The trim as a JSON-ready dict (degrees, percent and SI, as the keys say);
    ``variant``: what :func:`variant_of` says of the system it ran on (None: not given)."""
    o = res.outputs
    c = res.controls
    d = phases.derived(res) if res.converged else {}
    fc = res.condition
    deg = math.degrees

    def pct(x):
        return 100.0 * x

    rep = {
        "phase": res.phase,
        "variant": variant,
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
        # the secondary jet's own momentum, left out of the trim (a named convention:
        # ftv/trim/secondary_jet.py), per engine, and as % of the engine's net thrust
        **_secondary_jets(res),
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


def _secondary_jets(res: TrimResult) -> dict:
    """``secondary_jet_thrust_N`` [L, R] and ``secondary_jet_pct_of_thrust`` [L, R] of a
    trim (``ftv.trim.secondary_jet``), from the data of the system's own FMUs
    (``secondary_jet_source`` says whose); None for an engine whose number cannot be given
    (a trim that did not converge, an output the system lacks) and for both when the data
    cannot be established (``secondary_jet_refused`` says why and what would give it)."""
    o, fc, data = res.outputs, res.condition, res.jet_data
    if data is None:
        data = "the trim was not made through ftv.trim.api, which reads the system's data"
    refused = data if isinstance(data, str) else None
    F, pct = [], []
    for s in "LR":
        jet = None
        if res.converged and refused is None:
            jet = secondary_jet(data, o.get(f"mdot_s_{s}_kg_s", math.nan),
                                o.get(f"spool_{s}", math.nan),
                                o.get(f"bleed_fraction_{s}", math.nan), fc.V, fc.h)  # fmt: skip
            if isinstance(jet, str):  # this engine's figure is not given: say why
                refused, jet = f"engine {s}: {jet}", None
        T = o.get(f"thrust_{s}_N", math.nan)
        F.append(None if jet is None else jet["thrust_N"])
        ok = jet is not None and math.isfinite(T) and T > 0.0
        pct.append(100.0 * jet["thrust_N"] / T if ok else None)
        if refused is None and jet is not None and not ok:
            refused = f"engine {s}: the trim gives no positive thrust_{s}_N (the percentage's)"
    if refused is None and not res.converged:
        refused = "the trim did not converge"
    return {
        "secondary_jet_thrust_N": F,
        "secondary_jet_pct_of_thrust": pct,
        "secondary_jet_source": None if isinstance(data, str) else data.source,
        "secondary_jet_refused": refused,
    }


def format_report(rep: dict) -> str:
    """A human-readable summary of a trim report (its first line the variant, if named)."""
    v = rep.get("variant")
    head = [f"variant {v['name']}: {v['summary']}"] if v else []
    if not rep["feasible"]:
        if rep.get("minimize"):
            head.append(f"minimize {rep['minimize']}: no combination of slot states trims")
        line = (
            f"{rep['phase']} at V = {rep['V_m_s']:.2f} m/s: NOT TRIMMABLE - limiting: "
            f"{rep['limiting']}: {rep['message']}"
        )
        return "\n".join([*head, line])
    lines = [
        *head,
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
    lines.append(_secondary_jet_line(rep))
    r = rep.get("radius_m")
    if r is not None:
        lines.append(f"  radius = {r:.2f} m" if math.isfinite(r) else
                     "  radius = infinite (a straight path, to the trim's tolerance)")  # fmt: skip
    if rep.get("turn_rate_deg_s") is not None:
        lines.append(f"  turn rate = {rep['turn_rate_deg_s']:.4f} deg/s")
    if rep["phase"] == "pullup":
        lines.append(f"  along-path acceleration = {rep['V_dot_m_s2']:.4f} m/s**2")
    lines += _min_air_lines(rep)
    lines.append(
        f"  max residual = {rep['max_residual']:.2e}, {rep['iterations']} iterations, "
        f"{rep['evaluations']} evaluations, {1e3 * rep['wall_s']:.1f} ms"
    )
    return "\n".join(lines)


def _secondary_jet_line(rep: dict) -> str:
    """The report's secondary-jet line: the figure and whose data it is, or why not."""
    head = "  secondary jet momentum, left out (convention, ftv/trim/secondary_jet.py)"
    F, pct = rep.get("secondary_jet_thrust_N"), rep.get("secondary_jet_pct_of_thrust")
    if F and None not in F and pct and None not in pct:
        return (
            f"{head} = {F[0]:.2f} / {F[1]:.2f} N (L/R), {pct[0]:.1f} / {pct[1]:.1f} % of the "
            f"thrust; data of {rep.get('secondary_jet_source')}"
        )
    return f"{head}: not given: {rep.get('secondary_jet_refused')}"


def _min_air_lines(rep: dict) -> list[str]:
    """The lines a minimum-air trim adds to :func:`format_report` (none for a plain one)."""
    if not rep.get("minimize"):
        return []
    n = len(rep["combinations"])
    bad = len(rep["combinations_infeasible"])
    lines = [
        f"  minimum {rep['minimize']}: {rep['secondary_air_kg_s']:.5f} kg/s "
        f"({rep['secondary_air_pct']:.3f} % of the primary flow), combination "
        f"[{rep['combination_label']}] - the least of {n - bad} that trim ({bad} of {n} "
        "combinations of slot states do not)",
    ]
    if rep["plain_secondary_air_kg_s"] is not None:
        lines.append(
            f"  plain trim: {rep['plain_secondary_air_kg_s']:.5f} kg/s "
            f"({rep['plain_secondary_air_pct']:.3f} %), throttle "
            f"{rep['plain_throttle'][0]:.4f} / {rep['plain_throttle'][1]:.4f}; saved "
            f"{rep['air_saved_kg_s']:.5f} kg/s = {rep['air_saved_pct_points']:.3f} % points "
            f"({rep['air_saved_relative_pct']:.2f} % of the plain trim's air)"
        )
    else:
        lines.append("  plain trim: does not trim (nothing to compare with)")
    active = "; ".join(rep["active_constraints"]) or "none"
    lines.append(f"  active constraints (besides residuals = 0): {active}")
    lines.append(
        f"  combinations: {rep['min_air_evaluations']} plant evaluations, "
        f"{rep['min_air_wall_s']:.1f} s (the trim lines above are the chosen combination's)"
    )
    lines.append(
        "  slot states: off = no flow; on- / on+ = flowing with a negative / positive "
        "command, at least the dead-zone flow"
    )
    return lines
