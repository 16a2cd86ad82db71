"""The composed FMU system as a trim plant (``ftv.trim.plant.Plant``).

The system is held in FMI initialization mode: the trim writes the airframe's initial
state parameters (``airframe.u_0`` ... ``airframe.h_0``) and the controls' commands,
the master propagates the connections through every component, and the airframe's
state-derivative outputs (``der_u`` ...) are the residuals. So the trim sees whatever
components the system holds: a swapped co-flow map or bleed penalty changes the trim.
"""

from __future__ import annotations

import re

from ..core.models.kinematics import state_from_condition
from ..core.models.rigid_body import STATE_NAMES
from ..master.errors import FMUStatusError, FMUValueError, MasterError, StepTimeoutError
from ..master.system import CoSimSystem
from .plant import CONTROL_NAMES, PlantError, PlantResult

#: "name = value" in a component's error message (FtvSlave names the input or quantity)
#: a name starts a word (the lookbehind): every start position inside a long word was
#: tried again, quadratic in the message (1.2 s for an 8000-letter word)
_NAMED_VALUE = re.compile(r"(?<![\w.])'?([A-Za-z_][\w.]*)'? = (-?(?:\d[\d.eE+-]*|nan|inf))")


def limiting_of(exc: MasterError) -> str:
    """What a trim's ``limiting`` names for a component failure: ``component`` (the SSP
    element), then the variable and value when the component's message names them, e.g.
    ``bleed_penalty.bleed_fraction_L = 0.4162``."""
    comp = getattr(exc, "component", None)
    if isinstance(exc, FMUValueError):
        return f"{comp}.{exc.variable} = {exc.value!r}"
    if comp is None:
        m = re.search(r"component '([^']+)'", str(exc))
        comp = m.group(1) if m else None
    if comp is None:
        return "component"
    detail = getattr(exc, "detail", None) or str(exc)
    if isinstance(exc, FMUStatusError):
        detail = detail.split(": ", 1)[-1]  # after the FMU's "<model> instance ...: " prefix
    m = _NAMED_VALUE.search(detail)
    if m is None:
        return str(comp)
    try:  # to 10 digits: 249.99999999999997 (the airframe's V of a 250 m/s state) is 250
        value = f"{float(m.group(2)):.10g}"
    except ValueError:
        value = m.group(2)
    return f"{comp}.{m.group(1)} = {value}"


STATE_PARAMS = [f"airframe.{n}_0" for n in STATE_NAMES]
DERIVATIVES = [f"airframe.der_{n}" for n in STATE_NAMES]
LOADS = ["airframe.n_x", "airframe.n_y", "airframe.n_z"]
#: the airframe's stall angle at the Mach of its state (an output that depends on the
#: state alone); an airframe without it gives only ``alpha_max``, its lowest over Mach
STALL = "airframe.alpha_stall"
CONTROL_PARAMS = [f"controls.{n}_cmd" for n in CONTROL_NAMES]
#: the secondary mass flows (kg/s) the nozzles take: the minimum-air trim's objective
SECONDARY_FLOWS = ["nozzle.mdot_s_L", "nozzle.mdot_s_R"]
#: plant outputs reported with every trim (component.connector -> report name)
REPORTED = {
    "engine.thrust_L": "thrust_L_N",
    "engine.thrust_R": "thrust_R_N",
    "engine.mdot_p_L": "mdot_p_L_kg_s",
    "engine.mdot_p_R": "mdot_p_R_kg_s",
    "engine.fuel_flow": "fuel_flow_kg_s",
    "engine.fuel_flow_L": "fuel_flow_L_kg_s",
    "engine.fuel_flow_R": "fuel_flow_R_kg_s",
    "engine.mdot_c_L": "mdot_c_L_kg_s",
    "engine.mdot_c_R": "mdot_c_R_kg_s",
    "engine.mdot_bleed_L": "mdot_bleed_L_kg_s",
    "engine.mdot_bleed_R": "mdot_bleed_R_kg_s",
    "bleed_penalty.bleed_fraction_L": "bleed_fraction_L",
    "bleed_penalty.bleed_fraction_R": "bleed_fraction_R",
    "engine.spool_L": "spool_L",
    "engine.spool_R": "spool_R",
    "engine.EGT_L": "EGT_L_K",
    "engine.EGT_R": "EGT_R_K",
    "coflow_map.alpha_T_L": "alpha_T_L_rad",
    "coflow_map.alpha_T_R": "alpha_T_R_rad",
    "coflow_map.beta_T": "beta_T_rad",
    "coflow_map.ms_total_L": "ms_total_L",
    "coflow_map.ms_total_R": "ms_total_R",
    "nozzle.mdot_s_L": "mdot_s_L_kg_s",
    "nozzle.mdot_s_R": "mdot_s_R_kg_s",
    "bleed_penalty.thrust_factor_L": "thrust_factor_L",
    "bleed_penalty.thrust_factor_R": "thrust_factor_R",
    "bleed_penalty.fuel_factor_L": "fuel_factor_L",
    "bleed_penalty.fuel_factor_R": "fuel_factor_R",
    "bleed_penalty.supply_power": "supply_power_W",
    "airframe.alpha": "alpha_rad",
    "airframe.beta": "beta_rad",
    "airframe.Mach": "Mach",
    "airframe.qbar": "qbar_Pa",
    "airframe.gamma": "gamma_rad",
}


class FMUPlant:
    """Trim plant over a CoSimSystem in initialization mode."""

    def __init__(self, system: CoSimSystem):
        self.system = system
        if system.mode == "instantiated":
            system.initialize()
        if system.mode != "initialization":
            raise MasterError("the trim plant needs the system in initialization mode")
        if "start_steady" in system.components[system.index["engine"]].vars:
            # a trim moves the throttle: the spools at its steady speed, not at the spool_*_0
            # the SSP binds (the engine FMU's start: false); a flight from the trim too
            system.set("engine.start_steady", True)
        self._set_state = system.vr_setter(STATE_PARAMS)
        self._set_controls = system.vr_setter(CONTROL_PARAMS)
        self._get = system.vr_getter(DERIVATIVES + LOADS)
        self._get_reported = system.vr_getter(list(REPORTED))
        self._get_air = system.vr_getter(SECONDARY_FLOWS)
        self._limits = self._read_limits()
        af = system.components[system.index["airframe"]]
        self._has_stall = "alpha_stall" in af.vars
        #: one fmi2GetReal of the airframe (``system.get`` goes through fmpy's checks)
        self._get_stall = system.vr_getter([STALL]) if self._has_stall else None
        r_dead = system.get("coflow_map.r_dead")
        self._dead = {"ms_pitch_L": r_dead, "ms_pitch_R": r_dead, "ms_yaw": r_dead}
        #: evaluations, and those a component refused (``PlantError``)
        self.evaluations = 0
        self.errors = 0

    def _read_limits(self) -> dict[str, tuple[float, float]]:
        s = self.system
        lim: dict[str, tuple[float, float]] = {}
        t_lo, t_hi = self._var_range("engine.throttle_L", (0.0, 1.0))
        for n in ("throttle_L", "throttle_R"):
            lim[n] = (t_lo, t_hi)
        r_max = s.get("coflow_map.r_max")
        for n in ("ms_pitch_L", "ms_pitch_R", "ms_yaw"):
            lim[n] = (-r_max, r_max)
        lim["alpha"] = (s.get("airframe.alpha_min"), s.get("airframe.alpha_max"))
        return lim

    def _var_range(self, key: str, default: tuple[float, float]) -> tuple[float, float]:
        cname, vname = key.split(".", 1)
        comp = self.system.components[self.system.index[cname]]
        var = comp.vars[vname]
        lo = float(var.min) if getattr(var, "min", None) is not None else default[0]
        hi = float(var.max) if getattr(var, "max", None) is not None else default[1]
        return lo, hi

    def limits(self) -> dict[str, tuple[float, float]]:
        return dict(self._limits)

    def dead_zone(self, control: str) -> float:
        return self._dead.get(control, 0.0)

    def stall_angle(self, condition) -> float:
        """The highest trimmable alpha (rad) at the Mach of ``condition``: the airframe's
        ``alpha_stall`` output at that state (issue 27), or, for an airframe that has no
        such output, its ``alpha_max`` (the lowest stall angle over every Mach)."""
        if not self._has_stall:
            return self._limits["alpha"][1]
        self._set_state(state_from_condition(condition))
        try:
            return self._get_stall()[0]
        except MasterError as exc:
            raise PlantError(str(exc), limiting_of(exc)) from None

    def evaluate(self, x, controls) -> PlantResult:
        return self._evaluate(x, controls, True)

    def evaluate_residuals(self, x, controls) -> PlantResult:
        """``evaluate`` without the reported outputs (``outputs`` empty): what a trim's
        trial points need, one fmi2GetReal of the airframe instead of one per component."""
        return self._evaluate(x, controls, False)

    def _evaluate(self, x, controls, report: bool) -> PlantResult:
        self.evaluations += 1
        try:
            self._set_state(x)
            self._set_controls([controls[n] for n in CONTROL_NAMES])
            self.system.propagate()
            vals = self._get()
            reported = self._get_reported() if report else None
        except StepTimeoutError:  # not a verdict on the point: the system stopped
            raise
        except MasterError as exc:
            self._recover()
            self.errors += 1
            raise PlantError(str(exc), limiting_of(exc)) from None
        self._good = [list(c.out_val) for c in self.system.components]
        xdot = vals[:12]
        n_body = (vals[12], vals[13], vals[14])
        outputs = {} if reported is None else dict(zip(REPORTED.values(), reported, strict=True))
        return PlantResult(xdot, n_body, outputs)

    _good: list[list[float]] | None = None

    def _recover(self) -> None:
        """After a failed evaluation: the connections hold what the components computed
        at the last evaluation that succeeded, and every input is written again at the
        next one. (A failed propagation leaves outputs of the failed point, and inputs a
        component refused, in the connections: an algebraic loop that starts from the
        values its members hold would start from them, and fail again at any point.)"""
        system = self.system
        in_loop = {c for grp in system.loops for c in grp}
        for i, comp in enumerate(system.components):
            if self._good is not None:
                comp.out_val[:] = self._good[i]
            comp.forget_inputs()
            if i in in_loop:
                comp.dirty = False

    def secondary_flow_kg_s(self) -> float:
        """The total secondary mass flow (kg/s, both nozzles) at the last evaluation that
        succeeded (the connections hold its values): the minimum-air trim's objective,
        one fmi2GetReal of the nozzle instead of every reported output."""
        try:
            return float(sum(self._get_air()))
        except MasterError as exc:
            raise PlantError(str(exc), limiting_of(exc)) from None

    def evaluate_fresh(self, x, controls) -> PlantResult:
        """``evaluate`` with nothing taken from earlier evaluations: every component's
        inputs are written again (so each FMU computes its outputs again) and every
        output is read again, as at the first evaluation."""
        system = self.system
        in_loop = {c for grp in system.loops for c in grp}
        for i, comp in enumerate(system.components):
            comp.forget_inputs()  # every input is written again: the FMU computes again
            if i not in in_loop:  # (a loop starts from the values its members hold: a
                comp.dirty = True  # member's held input may be the last point's)
        return self.evaluate(x, controls)
