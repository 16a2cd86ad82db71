"""The mission section of ``ftv paper``: the example mission flown closed-loop through the
FMUs, its figures, and the secondary-air supplies compared for it (a tank, an electric
compressor, engine bleed), with the co-flow map and the supply swapped."""

from __future__ import annotations

import shutil
from pathlib import Path

from ..mission.sizing import extra_fuel_text
from ..mission.spec import load_mission, parse_mission
from ..resources import source_path

EXAMPLE = source_path("missions/example.toml")
#: a short mission for the quick report (tests): a level hold and a short turn
QUICK = {
    "mission": {"name": "quick", "min_altitude": "-20 m"},
    "launch": {"speed": "80 m/s", "gamma": "0 deg", "altitude": "0 m"},
    "segment": [
        {"name": "hold", "kind": "cruise", "speed": "80 m/s", "altitude": "0 m",
         "duration": "3 s"},
        {"name": "turn", "kind": "turn", "speed": "80 m/s", "bank": "20 deg",
         "heading_change": "5 deg"},
    ],
}  # fmt: skip


def _cases(ssp: Path, quick: bool):
    cases = [("closed-loop", "quadratic map, engine bleed", "closed-loop", None)]
    if quick:
        return cases
    cases.append(
        ("external-air", "quadratic map, external supply", "closed-loop-external-air", None)
    )
    cases.append(
        ("tabulated-map", "tabulated map, engine bleed", "closed-loop-tabulated-map", None)
    )
    return cases


def _has_closed_loop(ssp: Path) -> bool:
    if ssp.is_dir():
        return (ssp / "closed-loop.ssd").is_file()
    import zipfile

    try:
        with zipfile.ZipFile(ssp) as z:
            return "closed-loop.ssd" in z.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


def mission_section(ssp: Path, work: Path, quick: bool, log=print) -> str:
    """Fly the mission(s), put figures in ``work/figures`` and data in ``work/data``, and
    return the report's Markdown section."""
    head = "\n## Mission: closed-loop flight and secondary-air sizing\n\n"
    if not _has_closed_loop(Path(ssp)):
        return head + (
            f"The SSP {Path(ssp).name} has no closed-loop variant (the Autopilot FMU), so no "
            "mission was flown; `python build_fmus.py` writes it (after `ftv autopilot "
            "design`).\n"
        )
    if quick or not EXAMPLE.is_file():
        mission = parse_mission(QUICK)
        what = "a short quick-mode mission (level hold, 5 deg turn)"
    else:
        mission = load_mission(EXAMPLE)
        what = "the example mission `missions/example.toml`"
    rows, figs = _fly_cases(mission, ssp, work, quick, log)
    lines = [
        head,
        f"The CTAT flies {what} closed-loop through the FMUs: the Autopilot FMU (a "
        "gain-scheduled LQR tracker designed on the FMU system's own linearisation at six "
        "level trims, `ftv autopilot design`) replaces the constant Controls, and the throttles "
        "and the co-flow thrust vectoring are the only controls. Thrust/weight is 0.84, so the "
        "mission starts from a launch, not a vertical take-off. Each flight records every "
        "connector; the supply sizing integrates the secondary flow, the electric compressor's "
        "power and the engine-bleed fuel over the flight (`ftv fly`, ftv/mission/sizing.py).\n",
        "| flight | complete | duration [s] | secondary air [kg] | "
        "peak flow, both engines [kg/s] | peak compressor power [kW] | "
        "tank [L] / loaded [kg] | battery [kg] | bleed extra fuel [kg] | saturated [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, res in rows:
        t = res.sizing["total"]
        dur = sum(s["duration_s"] for s in res.sizing["segments"])
        sat = sum(s["saturated_s"] for s in res.sizing["segments"])
        done = (
            "yes"
            if res.complete
            else (
                f"no: {res.stopped['segment']} at {res.stopped['time_s']:.1f} s, "
                f"{res.stopped['reason']}"
            )
        )
        lines.append(
            f"| {label} | {done} | {dur:.1f} | {t['secondary_air_kg']:.3f} | "
            f"{t['peak_secondary_flow_kg_s']:.4f} | {t['peak_supply_power_W'] / 1e3:.2f} | "
            f"{t['tank_volume_L']:.1f} / {t['tank_loaded_mass_kg']:.1f} | "
            f"{t['compressor_battery_mass_kg']:.2f} | {extra_fuel_text(t).removesuffix(' kg')} "
            f"| {sat:.1f} |"
        )
    a = rows[0][1].sizing["assumptions"]
    lines.append(
        f"\nTank at {a['tank_pressure_Pa']['value'] / 1e5:.0f} bar, shell "
        f"{a['tank_specific_mass_kg_per_L']['value']:.2f} kg/L; battery "
        f"{a['battery_specific_energy_J_kg']['value'] / 3600:.0f} Wh/kg and "
        f"{a['battery_specific_power_W_kg']['value']:.0f} W/kg (sized by the larger need), "
        f"motor {a['motor_efficiency']['value']:.2f}; sources in the sizing JSON "
        "(data/mission_*_sizing.json). Each row compares the supply flown with the other "
        "one at every instant of the flight: the same flight condition, the same net "
        "thrust of each engine and the same secondary flow, with steady engines "
        "(ftv/mission/sizing.py). The compressor, tank and battery columns size an "
        "external supply (ExternalAirSupply: ram-fed compressor to the primary nozzle's "
        "total pressure) for that flow; for an engine-bleed flight at the spool speed the "
        "unbled engines would need for its thrust - what replacing its bleed would take, "
        "not a power it drew. The bleed extra fuel is, for an engine-bleed flight, the "
        "fuel it burnt less the unbled engines' for the same thrust; for an "
        "external-supply flight, the fuel of engines bleeding the same ms/mp for the same "
        "thrust (at a higher spool speed) less the fuel it burnt. Flying the other supply "
        "checks both (tests/test_closed_loop.py: a 12 s hold, fuel within 0.2 and 1.5 %, "
        "compressor power within 5 %).\n"
    )
    for label, f in figs:
        lines.append(f"![{label}](figures/{f})")
        if f.endswith(".png"):  # the SVG beside it
            lines.append(f"([SVG](figures/{f[: -len('.png')]}.svg))")
    return "\n".join(lines) + "\n"


def _fly_cases(mission, ssp: Path, work: Path, quick: bool, log):
    """Fly the mission on each closed-loop variant; its data and figures into ``work``."""
    from ..mission.fly import fly

    rows, figs = [], []
    for tag, label, variant, swaps in _cases(Path(ssp), quick):
        out = work / f"mission_{tag}"
        res = fly(mission, out, ssp=ssp, variant=variant, swaps=swaps, progress=False)
        log(
            f"mission {mission.name} ({label}): {'complete' if res.complete else 'stopped'}, "
            f"{res.wall_s:.1f} s wall"
        )
        shutil.move(str(out / "sizing.json"), str(work / "data" / f"mission_{tag}_sizing.json"))
        if (out / "trajectory.csv").is_file():
            shutil.move(str(out / "trajectory.csv"), str(work / "data" / f"mission_{tag}.csv"))
        for name in ("mission_time", "ground_track"):
            if (out / f"{name}.png").is_file():
                dest = work / "figures" / f"{name}_{tag}.png"
                shutil.move(str(out / f"{name}.png"), str(dest))
                if (out / f"{name}.svg").is_file():  # the SVG beside each PNG
                    shutil.move(str(out / f"{name}.svg"), str(dest.with_suffix(".svg")))
                figs.append((label, dest.name))
        shutil.rmtree(out, ignore_errors=True)
        rows.append((label, res))
    return rows, figs
