"""The closed-loop system linearised through the FMUs (the check of the autopilot design).

The closed-loop SSP variant (``closed-loop``: every FMU plus the Autopilot) is held in
initialization mode, like the trim plant (ftv.trim.system_plant): the states are written as
parameters (the airframe's ``u_0 ... h_0``, the engine's ``spool_L_0``/``spool_R_0`` with
``start_steady`` off, the autopilot's integrators ``xi_*_0``), the master propagates the
connections (airframe -> autopilot -> co-flow map -> ... -> airframe loads), and the
derivatives are read back: the airframe's ``der_*``, the autopilot's ``der_xi_*``, and the
spool lag ``(N_cmd(throttle) - N) / tau`` (the engine's first-order spool, whose derivative
the engine does not output; N_cmd affine in the throttle, ftv.core.propulsion.engine).

States (15): u v w p q r phi theta psi h N_L N_R xi_V xi_gamma xi_phi (p_N, p_E left out:
nothing depends on them). With the altitude and heading holds engaged (vertical mode 1,
lateral mode 1) every state is fed back, so a stable design has every eigenvalue in the
open left half-plane. The equilibrium is found by Newton's method on the same residuals
(starting from the level trim of the open-loop system), and the Jacobian of the last
iteration, by central differences, is the closed-loop A.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.models.rigid_body import STATE_NAMES

STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "h",
          "spool_L", "spool_R", "xi_V", "xi_gamma", "xi_phi")  # fmt: skip
_AIRFRAME = [n for n in STATE_NAMES if n not in ("p_N", "p_E")]
#: finite-difference steps (SI): 1e-5 of the scale of each state (ftv.trim.linearize)
_STEP = {"u": 1e-4, "v": 1e-4, "w": 1e-4, "p": 1e-5, "q": 1e-5, "r": 1e-5, "phi": 1e-5,
         "theta": 1e-5, "psi": 1e-5, "h": 0.01, "spool_L": 1e-5, "spool_R": 1e-5,
         "xi_V": 1e-4, "xi_gamma": 1e-5, "xi_phi": 1e-5}  # fmt: skip


@dataclass
class ClosedLoopModel:
    V: float
    x0: np.ndarray
    A: np.ndarray
    residual: float  # largest |derivative| at the equilibrium found
    eigenvalues: np.ndarray

    @property
    def margin(self) -> float:
        """-max Re(lambda), 1/s (> 0: stable)."""
        return float(-np.max(self.eigenvalues.real))


class ClosedLoopPlant:
    """x -> x' of the closed-loop FMU system in initialization mode."""

    def __init__(
        self,
        system,
        V_ref: float,
        h_ref: float = 0.0,
        psi_ref: float = 0.0,
        vertical_mode: int = 1,
        gamma_ref: float = 0.0,
    ):
        from ..core.propulsion.engine import MicroJet
        from ..core.vehicle import load_vehicle

        self.system = system
        if system.mode == "instantiated":
            system.initialize()
        system.set("engine.start_steady", False)
        refs = (
            ("V_ref", V_ref),
            ("h_ref", h_ref),
            ("psi_ref", psi_ref),
            ("gamma_ref", gamma_ref),
            ("phi_ref", 0.0),
            ("q_ref", 0.0),
        )
        for k, v in refs:
            system.set(f"autopilot.{k}", v)
        system.set("autopilot.vertical_mode", vertical_mode)
        system.set("autopilot.lateral_mode", 1)
        self.idle = MicroJet.from_vehicle(load_vehicle()).idle_fraction
        self.tau = float(system.get("engine.tau_spool"))
        params = [f"airframe.{n}_0" for n in _AIRFRAME]
        params += ["engine.spool_L_0", "engine.spool_R_0"]
        params += [f"autopilot.{n}_0" for n in ("xi_V", "xi_gamma", "xi_phi")]
        self._set = system.vr_setter(params)
        self._get = system.vr_getter(
            [f"airframe.der_{n}" for n in _AIRFRAME]
            + ["autopilot.throttle_L", "autopilot.throttle_R"]
            + [f"autopilot.der_{n}" for n in ("xi_V", "xi_gamma", "xi_phi")]
        )

    def f(self, x) -> np.ndarray:
        self._set(list(x))
        self.system.propagate()
        d = self._get()
        n = len(_AIRFRAME)
        thr = d[n : n + 2]
        Nd = [(self.idle + t * (1.0 - self.idle) - N) / self.tau for t, N in zip(thr, x[10:12])]
        return np.array([*d[:n], *Nd, *d[n + 2 :]])

    def jacobian(self, x, columns=None) -> np.ndarray:
        cols = range(len(STATES)) if columns is None else columns
        J = np.empty((len(STATES), len(cols)))
        for j, k in enumerate(cols):
            name = STATES[k]
            h = _STEP[name]
            xp, xm = np.array(x, float), np.array(x, float)
            xp[k] += h
            xm[k] -= h
            J[:, j] = (self.f(xp) - self.f(xm)) / (2.0 * h)
        return J


def closed_loop_model(
    system, V: float, h: float = 0.0, open_loop_trim=None, newton_iter: int = 4
) -> ClosedLoopModel:
    """Equilibrium and linearisation of the closed-loop ``system`` (a CoSimSystem of a
    closed-loop variant) flying level at V (m/s), altitude h (m), heading 0.
    ``open_loop_trim``: the level TrimResult of the matching open-loop system, the start."""
    plant = ClosedLoopPlant(system, V, h)
    if open_loop_trim is not None:
        s = open_loop_trim.state
        N = plant.idle + open_loop_trim.controls["throttle_L"] * (1.0 - plant.idle)
        x = np.array([*(s[i] for i, n in enumerate(STATE_NAMES) if n not in ("p_N", "p_E")),
                      N, N, 0.0, 0.0, 0.0])  # fmt: skip
    else:
        x = np.zeros(len(STATES))
        x[0], x[10], x[11] = V, 0.8, 0.8
    x[9] = h
    for _ in range(newton_iter):  # Newton; the last Jacobian, at the equilibrium, is A
        r = plant.f(x)
        J = plant.jacobian(x)
        if np.max(np.abs(r)) < 1e-10:
            break
        x = x + np.linalg.lstsq(J, -r, rcond=None)[0]
    else:
        r = plant.f(x)
        J = plant.jacobian(x)
    return ClosedLoopModel(V, x, J, float(np.max(np.abs(r))), np.linalg.eigvals(J))


def equilibrium(plant: ClosedLoopPlant, x, iterations: int = 6, fixed=()) -> np.ndarray:
    """Newton's method on the closed-loop residuals (the states in ``fixed`` held, their
    derivatives not asked to vanish: e.g. h in a steady climb)."""
    free = [k for k, n in enumerate(STATES) if n not in fixed]
    x = np.array(x, float)
    for _ in range(iterations):
        r = plant.f(x)[free]
        J = plant.jacobian(x, free)[free]
        dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        x[free] += dx
        if np.max(np.abs(dx)) < 1e-10:
            break
    return x


def launch_equilibrium(system, V: float, gamma: float, h: float, psi: float) -> tuple[list, float]:
    """The closed-loop system's steady wings-level climb at V and gamma (the autopilot in
    flight-path mode, heading held), h held: (airframe state u..h with p_N = p_E = 0, the
    largest residual left). The integrators are left at their equilibrium values in the
    system (``autopilot.xi_*_0``) and the spools at theirs (``engine.spool_*_0``)."""
    import math

    plant = ClosedLoopPlant(system, V, h, psi, vertical_mode=0, gamma_ref=gamma)
    a0 = 0.05
    x = np.zeros(len(STATES))
    x[0], x[2], x[7], x[8], x[9] = V * math.cos(a0), V * math.sin(a0), a0 + gamma, psi, h
    x[10] = x[11] = 0.9
    x = equilibrium(plant, x, 8, fixed=("h",))
    free = [k for k, n in enumerate(STATES) if n != "h"]
    res = float(np.max(np.abs(plant.f(x)[free])))
    airframe = dict(zip(STATES, x, strict=True))
    state = [airframe.get(n, 0.0) for n in STATE_NAMES]
    return state, res


#: the integrators a level trim sets: the speed and flight-path ones (the bank one stays at
#: 0: a trim is wings level, v = p = r = phi = 0, and needs no lateral integral)
TRIMMED_INTEGRATORS = ("xi_V", "xi_gamma")


def trimmed_integrators(system, iterations: int = 4) -> tuple[dict[str, float], float]:
    """The autopilot integrators (TRIMMED_INTEGRATORS, in the FMU's units m and rad.s) at
    which the closed-loop ``system`` (a CoSimSystem of a closed-loop variant, its parameter
    sets applied) is in equilibrium where its SSP starts it: the airframe's state and the
    engines' spools as bound (the open-loop variant's trim), the references at the start's
    speed and altitude. Gauss-Newton on every state derivative of :class:`ClosedLoopPlant`
    with the integrators the only unknowns (the autopilot's law is affine in them inside
    its limits). Returns (values, the largest derivative left)."""
    system.initialize()
    x = np.array([float(system.get(f"airframe.{n}")) for n in _AIRFRAME]
                 + [float(system.get(f"engine.{n}")) for n in ("spool_L", "spool_R")]
                 + [float(system.get(f"autopilot.{n}")) for n in STATES[12:]])  # fmt: skip
    plant = ClosedLoopPlant(system, float(system.get("airframe.V")), x[STATES.index("h")])
    free = [STATES.index(n) for n in TRIMMED_INTEGRATORS]
    for _ in range(iterations):
        r = plant.f(x)
        if np.max(np.abs(r)) < 1e-12:
            break
        x[free] += np.linalg.lstsq(plant.jacobian(x, free), -r, rcond=None)[0]
    return {n: float(x[k]) for n, k in zip(TRIMMED_INTEGRATORS, free, strict=True)}, float(
        np.max(np.abs(plant.f(x)))
    )
