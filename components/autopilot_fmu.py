"""Autopilot FMU (component ``autopilot``): a gain-scheduled LQR tracker that flies the
CTAT with the throttles and the co-flow thrust vectoring. Same outputs as Controls; inputs
are the airframe's and engine's outputs and the reference inputs (ftv.core.autopilot); the
modes ``vertical_mode``, ``lateral_mode`` are tunable Integer parameters (configuration
that no component drives; a host changes them between communication points).

The gain schedule is data the FMU carries (ftv/data/ctat/autopilot_schedule.json in its
resources); the String parameter ``gain_schedule`` is only an override (another design's
JSON), empty by default, so no host needs a String parameter to fly the shipped design."""

import copy
import math

import numpy as np

from ftv.core.autopilot import (
    CHANNELS,
    COMMAND_RANGE,
    AutopilotLaw,
    GainSchedule,
    Measurements,
    OuterLoops,
    References,
    default_schedule_text,
)
from ftv.core.fmi.slave import Experiment, FtvSlave, Var

_MEAS = {
    "u": ("m/s", "body x velocity"), "v": ("m/s", "body y velocity"),
    "w": ("m/s", "body z velocity"), "p": ("rad/s", "roll rate"), "q": ("rad/s", "pitch rate"),
    "r": ("rad/s", "yaw rate"), "phi": ("rad", "bank (roll Euler angle)"),
    "theta": ("rad", "pitch Euler angle"), "psi": ("rad", "heading (yaw Euler angle)"),
    "h": ("m", "altitude"), "V": ("m/s", "true airspeed"), "gamma": ("rad", "flight-path angle"),
    "spool_L": ("1", "left spool speed N/Nmax"), "spool_R": ("1", "right spool speed N/Nmax"),
}  # fmt: skip
_REFS = ("V_ref", "h_ref", "gamma_ref", "phi_ref", "psi_ref", "q_ref")
_OUT_DESC = {
    "throttle_L": "left engine throttle (0 idle .. 1 max RPM)",
    "throttle_R": "right engine throttle (0 idle .. 1 max RPM)",
    "ms_pitch_L": "left pitch-slot secondary/primary mass-flow ratio, signed",
    "ms_pitch_R": "right pitch-slot secondary/primary mass-flow ratio, signed",
    "ms_yaw": "yaw-slot secondary/primary mass-flow ratio (both engines), signed",
}
_ALL_IN = (*_MEAS, *_REFS)
_XI = ("xi_V", "xi_gamma", "xi_phi")
_XI_UNIT = {"xi_V": "m", "xi_gamma": "rad.s", "xi_phi": "rad.s"}
#: the gain schedule the FMU carries (read when the module loads: a host may delete the
#: unpacked FMU later); "" if none was designed (then gain_schedule must be given)
_CARRIED = default_schedule_text()
#: the values a copy of the law keeps as they are (immutable, holding no object)
_PLAIN = frozenset((float, int, bool, type(None)))


class _Schedule(GainSchedule):
    """:class:`~ftv.core.autopilot.GainSchedule` whose ``trim`` gives its last answer again
    for the same commanded speed (it is a function of that speed alone, which holds over
    whole flight segments; a zero or NaN speed is computed again). The trim's three
    interpolations were half of a command's instructions (207 k of 409 k, callgrind, 25
    Dec 2026), and the autopilot commands four times a step with the error estimate. The
    same floats, bit for bit; the trim's array is handed out as a copy (a caller may
    change it)."""

    _last: tuple | None = None  # (V_ref, (alpha, spool, c_trim)) of the last trim

    def trim(self, V_ref: float):
        last = self._last
        if last is None or last[0] != V_ref or V_ref == 0.0:
            last = self._last = (V_ref, super().trim(V_ref))
        alpha, spool, c_trim = last[1]
        return alpha, spool, c_trim.copy()


class _Law(AutopilotLaw):
    """:class:`~ftv.core.autopilot.AutopilotLaw` whose deep copies (the FMU state's:
    fmi2GetFMUstate, fmi2SetFMUstate) share its gain schedule instead of copying it.
    The schedule is read-only data (:class:`~ftv.core.autopilot.GainSchedule`: arrays and
    the design's JSON, built once at initialization and never changed), so a state that
    shares it restores the same law bit for bit; copying it (its JSON's points, lists in
    dicts) made ``copy.deepcopy`` some 40 % of a closed-loop step (issue 30). Everything
    else is copied as ``deepcopy`` copies it, cheaper where the value is plain: a float,
    None or a tuple of floats (the rate-limited commands, where they started) kept as it
    is, the integrators (a float array) by ``ndarray.copy``, the outer-loop settings (a
    dataclass of floats) by ``copy.copy``; anything else by ``deepcopy``."""

    def __deepcopy__(self, memo):
        new = object.__new__(type(self))
        memo[id(self)] = new
        d = new.__dict__
        for name, value in self.__dict__.items():
            kind = type(value)
            if name == "schedule" or kind in _PLAIN:
                d[name] = value
            elif kind is tuple and all(type(v) is float for v in value):
                d[name] = value
            elif kind is np.ndarray and value.dtype == np.float64:
                d[name] = value.copy()
            elif kind is OuterLoops:
                d[name] = copy.copy(value)  # (its fields are floats)
            else:
                d[name] = copy.deepcopy(value, memo)
        return new


class Autopilot(FtvSlave):
    model_name = "Autopilot"
    description = (
        "CTAT autopilot: LQR tracker with integral action, gains scheduled over airspeed "
        "(designed by `ftv autopilot design` on the FMU system's linearisation); speed, "
        "flight-path/altitude/pitch-rate and bank/heading modes; throttle and co-flow "
        "limits with anti-windup; dead-zone inverse on the secondary-flow commands"
    )
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.02)
    state_exclude = ("schedule_obj",)

    variables = (
        *(Var(n, "input", start=80.0 if n in ("u", "V") else (0.8 if n.startswith("spool")
              else 0.0), unit=u, description=f"measured {d}") for n, (u, d) in _MEAS.items()),
        Var("V_ref", "input", start=80.0, unit="m/s", range=(1.0, 250.0),
            description="commanded airspeed (start: the packed SSP's 288 km/h cruise)"),
        Var("h_ref", "input", start=0.0, unit="m",
            description="commanded altitude (vertical mode 1)"),
        Var("gamma_ref", "input", start=0.0, unit="rad", range=(-0.8, 0.8),
            description="commanded flight-path angle (vertical mode 0)"),
        Var("phi_ref", "input", start=0.0, unit="rad", range=(-1.2, 1.2),
            description="commanded bank angle (lateral mode 0)"),
        Var("psi_ref", "input", start=0.0, unit="rad",
            description="commanded heading (lateral mode 1)"),
        Var("q_ref", "input", start=0.0, unit="rad/s", range=(-1.0, 1.0),
            description="commanded pitch rate (vertical mode 2, a pull-up)"),
        # the modes are configuration, not signals (no component drives them): tunable
        # parameters, set between communication points (FMI 2.0 sec. 4.2.4, FMI 3.0
        # Step Mode), e.g. by a mission at each segment (ftv.mission.fly)
        Var("vertical_mode", "parameter", "tunable", type=int, start=1, range=(0, 2),
            description="0: flight-path angle, 1: altitude hold, 2: pitch rate"),
        Var("lateral_mode", "parameter", "tunable", type=int, start=0, range=(0, 1),
            description="0: bank angle, 1: heading hold"),
        Var("gain_schedule", "parameter", type=str, start="",
            description="optional override of the gain schedule: a JSON schedule written by "
                        "`ftv autopilot design`; empty (the start value): the schedule this "
                        "FMU carries in its resources (ftv/data/ctat/autopilot_schedule.json, "
                        "the shipped design the closed-loop variants fly)"),
        Var("tau_h", "parameter", "tunable", start=4.0, unit="s", range=(0.1, None),
            description="altitude-hold time constant: gamma_c = (h_ref - h)/(tau_h V)"),
        Var("tau_psi", "parameter", "tunable", start=4.0, unit="s", range=(0.1, None),
            description="heading-hold time constant: phi_c = V (psi_ref - psi)/(g tau_psi)"),
        Var("gamma_max", "parameter", "tunable", start=math.radians(15.0), unit="rad",
            range=(0.0, 1.0), description="largest flight-path angle the altitude hold commands"),
        Var("phi_max", "parameter", "tunable", start=math.radians(45.0), unit="rad",
            range=(0.0, 1.2), description="largest bank the heading hold commands"),
        Var("accel_max", "parameter", "tunable", start=1.0, unit="m/s2", range=(1e-3, None),
            description="largest rate of the speed command"),
        Var("gamma_rate_max", "parameter", "tunable", start=math.radians(2.0), unit="rad/s",
            range=(1e-4, None), description="largest rate of the flight-path command"),
        Var("phi_rate_max", "parameter", "tunable", start=math.radians(10.0), unit="rad/s",
            range=(1e-4, None), description="largest rate of the bank command"),
        *(Var(f"{n}_0", "parameter", start=0.0, unit=_XI_UNIT[n],
              description=f"initial integrator {n} (a linearisation sets it in initialization)")
          for n in _XI),
        # clipped to the schedule's limits, inside these (GainSchedule checks them)
        *(Var(n, "output", unit="1", depends_on=_ALL_IN, range=COMMAND_RANGE[n],
              description=_OUT_DESC[n])
          for n in CHANNELS),
        Var("saturated", "output", unit="1", depends_on=_ALL_IN,
            description="1 while a throttle or secondary-flow command is clipped at its limit "
                        "(the integrators hold: anti-windup), else 0"),
        Var("scheduled", "output", unit="1", depends_on=("V",),
            description="1 while the airspeed lies within the design speeds of the schedule"),
        Var("V_c", "output", unit="m/s", depends_on=_ALL_IN,
            description="speed command the inner loop tracks (V_ref, rate-limited)"),
        Var("gamma_c", "output", unit="rad", depends_on=_ALL_IN,
            description="flight-path angle the inner loop tracks"),
        Var("phi_c", "output", unit="rad", depends_on=_ALL_IN,
            description="bank angle the inner loop tracks"),
        *(Var(n, "output", unit=_XI_UNIT[n], depends_on=(), description=f"integrator {n} (state)")
          for n in _XI),
        *(Var(f"der_{n}", "output", unit={"m": "m/s", "rad.s": "rad"}[_XI_UNIT[n]],
              depends_on=_ALL_IN, description=f"time derivative of {n} (0 while saturated)")
          for n in _XI),
    )  # fmt: skip

    def setup(self) -> None:
        self.schedule_obj = None

    def initialize(self, t0: float) -> None:
        self.schedule_obj = _Schedule.from_json(self.gain_schedule or _CARRIED)
        self.law = _Law(self.schedule_obj, self._loops())
        self.law.xi[:] = [getattr(self, f"{n}_0") for n in _XI]
        self.law.start(self._read()[0])

    def _loops(self) -> OuterLoops:
        return OuterLoops(
            self.tau_h,
            self.tau_psi,
            self.gamma_max,
            self.phi_max,
            self.accel_max,
            self.gamma_rate_max,
            self.phi_rate_max,
        )

    def parameters_changed(self) -> None:
        if getattr(self, "law", None) is not None:
            self.law.loops = self._loops()

    def _read(self):
        m = Measurements(*(getattr(self, n) for n in _MEAS))
        ref = References(
            *(getattr(self, n) for n in _REFS), int(self.vertical_mode), int(self.lateral_mode)
        )
        return m, ref

    def outputs(self, t: float) -> None:
        m, ref = self._read()
        cmd = self.law.command(m, ref)
        for n in CHANNELS:
            setattr(self, n, cmd.controls[n])
        self.saturated = 1.0 if cmd.saturated else 0.0
        self.scheduled = 1.0 if cmd.scheduled else 0.0
        self.gamma_c, self.phi_c, self.V_c = cmd.gamma_c, cmd.phi_c, cmd.V_c
        for n, x, d in zip(_XI, self.law.xi, cmd.rates, strict=True):
            setattr(self, n, float(x))
            setattr(self, f"der_{n}", 0.0 if cmd.saturated else d)

    def step(self, t: float, dt: float) -> None:
        m, ref = self._read()
        self.law.advance(m, ref, dt)
