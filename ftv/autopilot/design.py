"""Design the autopilot's gain schedule from the project's own linearisation.

At each design speed V_i the open-loop FMU system (SSP variant ``default``: quadratic
co-flow map, engine bleed) is trimmed in level cruise (``ftv.trim.api.trim_phase``) and
linearised through the FMUs with the spool lags as states (``ftv.trim.linearize.linearize``,
``include_spools=True``, ``dead_zone="edge"``: the secondary-flow columns are the effect
per unit command beyond the dead zone, i.e. per unit of the law's coordinate ``s``). The
10 states [u v w p q r phi theta N_L N_R] are augmented with the integrals of the speed,
flight-path-angle and bank errors::

    d(xi_V)/dt = dV = (u0 du + v0 dv + w0 dw) / V0
    d(xi_gamma)/dt = d(theta) - d(alpha),  d(alpha) = (u0 dw - w0 du) / (u0^2 + w0^2)
    d(xi_phi)/dt = d(phi)

and the gain is the continuous LQR ``K = R^-1 B' P`` (``scipy.linalg.solve_continuous_are``)
with Bryson weights ``Q = diag(1/x_max^2)``, ``R = diag(1/u_max^2)`` (``WEIGHTS``: the
largest deviation we accept in each state and control). The design also reports, at each
point, the closed-loop eigenvalues of the linear model with the outer loops closed
(altitude and heading hold, the states h and psi added) and of its sampled version
(zero-order hold at the co-simulation step, the spectral radius), so the margins are
stated, not assumed. The result is a JSON gain schedule written as the ``gain_schedule``
String parameter of a parameter set (``ftv autopilot design --out
ssp/resources/CTAT_autopilot.ssv``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg

from ..core.autopilot import CHANNELS, ERROR_STATES, SCHEDULE_VERSION, OuterLoops
from ..core.environment.atmosphere import G0
from ..ssp.generated import GAINS, write_generated

#: design speeds, m/s: 36 m/s is near the slowest level trim with pitch margin (the
#: pitch slot needs 20.4 % of the 22.2 % the map turns at 30 m/s); 105 m/s near the
#: fastest with throttle margin (0.95 at 105 m/s, 0.975 at 110 m/s)
DESIGN_SPEEDS_M_S = (36.0, 48.0, 62.0, 80.0, 95.0, 105.0)
#: Bryson weights: largest accepted deviation of each error state and control (SI, rad)
WEIGHTS = {
    "u": 2.0, "v": 2.0, "w": 2.0, "p": 0.5, "q": 0.3, "r": 0.3,
    "phi": 0.10, "theta": 0.10, "spool_L": 0.3, "spool_R": 0.3,
    "xi_V": 4.0, "xi_gamma": 0.10, "xi_phi": 0.15,
    "throttle_L": 0.08, "throttle_R": 0.08,
    "ms_pitch_L": 0.03, "ms_pitch_R": 0.03, "ms_yaw": 0.02,
}  # fmt: skip
#: smallest secondary-flow command beyond the dead zone for which a slot is opened
#: (0.2 % of the primary flow, about 0.1 deg of vectoring at the map's edge gain 1 rad):
#: below it the yaw slot stays shut in wings-level flight instead of blowing r_dead (1.12 %)
S_IDLE = 0.002
#: the co-simulation step the sampled-data check uses (the missions' step), s
CONTROL_STEP_S = 0.05


@dataclass
class DesignPoint:
    V: float
    alpha: float
    spool: float
    c_trim: dict[str, float]
    K: np.ndarray
    eig_inner: np.ndarray  # LQR closed loop (13 states)
    eig_outer: np.ndarray  # with altitude and heading hold (15 states)
    rho_sampled: float  # spectral radius with ZOH at CONTROL_STEP_S
    notes: list[str] = field(default_factory=list)

    @property
    def margin(self) -> float:
        """Distance of the slowest closed-loop eigenvalue (outer loops closed) from the
        imaginary axis, 1/s."""
        return float(-np.max(self.eig_outer.real))


def _s_coordinate(ms: float, r_dead: float) -> float:
    """The law's coordinate of a secondary-flow ratio: ms = sign(s)(r_dead + |s|)."""
    return math.copysign(max(abs(ms) - r_dead, 0.0), ms) if abs(ms) > r_dead else 0.0


def augmented(model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, x0) of the 13 error states of ``ERROR_STATES`` from a LinearModel with spools."""
    names = list(model.state_names)
    idx = [names.index(n) for n in ("u", "v", "w", "p", "q", "r", "phi", "theta")]
    idx += [names.index(n) for n in ("spool_L", "spool_R")]
    A10 = model.A[np.ix_(idx, idx)]
    B10 = model.B[idx]
    u0, v0, w0 = (float(model.x0[names.index(n)]) for n in ("u", "v", "w"))
    V0 = math.sqrt(u0 * u0 + v0 * v0 + w0 * w0)
    C = np.zeros((3, 10))
    C[0, :3] = (u0 / V0, v0 / V0, w0 / V0)
    uw = u0 * u0 + w0 * w0
    C[1, 7] = 1.0
    C[1, 0], C[1, 2] = w0 / uw, -u0 / uw  # - d(alpha)
    C[2, 6] = 1.0
    A = np.zeros((13, 13))
    A[:10, :10] = A10
    A[10:, :10] = C
    B = np.zeros((13, B10.shape[1]))
    B[:10] = B10
    return A, B, np.array([u0, v0, w0])


def lqr(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    Q = np.diag([1.0 / WEIGHTS[n] ** 2 for n in ERROR_STATES])
    R = np.diag([1.0 / WEIGHTS[n] ** 2 for n in CHANNELS])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def outer_loop_model(A, B, K, x_uvw, theta0: float, loops: OuterLoops) -> np.ndarray:
    """Closed-loop matrix (15 x 15) with h and psi appended and the altitude and heading
    holds closed, linearised about wings-level cruise (``ftv.core.autopilot``): the
    commands c = (gamma_c, phi_c) move the reference state x_r = D c (theta_r, phi_c and the
    turn's reference rates p_r, r_r) and the integrands (xi_gamma, xi_phi)."""
    u0, v0, w0 = x_uvw
    V0 = float(np.linalg.norm(x_uvw))
    st, ct = math.sin(theta0), math.cos(theta0)
    D = np.zeros((13, 2))
    D[7, 0] = 1.0  # theta_r = gamma_c + alpha0 cos(phi_c)
    D[6, 1] = 1.0  # phi_c
    D[3, 1] = -(G0 / V0) * st  # p_r = -psi_dot sin(theta_r), psi_dot = g tan(phi_c)/V
    D[5, 1] = (G0 / V0) * ct  # r_r = psi_dot cos(phi_c) cos(theta_r)
    E = np.zeros((13, 2))
    E[11, 0] = E[12, 1] = 1.0  # xi_gamma' = gamma - gamma_c, xi_phi' = phi - phi_c
    M = B @ K @ D - E  # X' = (A - B K) X + M c
    F = np.zeros((15, 15))
    F[:13, :13] = A - B @ K
    # h' = u s(theta) - v s(phi) c(theta) - w c(phi) c(theta)   (seed eq. 7)
    F[13, 0], F[13, 2], F[13, 7], F[13, 6] = st, -ct, u0 * ct + w0 * st, -v0 * ct
    F[14, 5] = 1.0 / ct  # psi' = (q s(phi) + r c(phi)) / c(theta)   (seed eq. 6)
    F[:13, 13] = M[:, 0] * (-1.0 / (loops.tau_h * V0))  # gamma_c = (h_ref - h)/(tau_h V)
    F[:13, 14] = M[:, 1] * (-V0 / (G0 * loops.tau_psi))  # phi_c = V (psi_ref - psi)/(g tau)
    return F


def design_point(system, V: float, loops: OuterLoops, r_dead: float) -> DesignPoint:
    from ..trim import api
    from ..trim.linearize import linearize

    res = api.trim_phase(system, "cruise", V=V, h=0.0)
    if not res.feasible:
        raise RuntimeError(
            f"autopilot design: the cruise at {V:g} m/s does not trim ({res.message}); "
            "remove that speed from the design speeds"
        )
    model = linearize(api.plant_for(system), res, include_spools=True, dead_zone="edge")
    A, B, xuvw = augmented(model)
    K = lqr(A, B)
    eig_inner = np.linalg.eigvals(A - B @ K)
    B_shut = B.copy()
    B_shut[:, CHANNELS.index("ms_yaw")] = 0.0  # the yaw slot shut (command below s_idle)
    eig_shut = np.linalg.eigvals(A - B_shut @ K)
    alpha0 = math.atan2(xuvw[2], xuvw[0])
    F = outer_loop_model(A, B_shut, K, xuvw, float(res.state[7]), loops)
    eig_outer = np.linalg.eigvals(F)
    Ad = scipy.linalg.expm(
        np.block([[A, B], [np.zeros((B.shape[1], 13 + B.shape[1]))]]) * CONTROL_STEP_S
    )
    Phi, Gam = Ad[:13, :13], Ad[:13, 13:]  # B with every channel: the sampled check
    rho = float(np.max(np.abs(np.linalg.eigvals(Phi - Gam @ K))))
    names = list(model.state_names)
    c_trim = {}
    for c in CHANNELS:
        v = float(res.controls[c])
        c_trim[c] = v if c.startswith("throttle") else _s_coordinate(v, r_dead)
    spool = float(model.x0[names.index("spool_L")])
    notes = list(model.notes)
    notes.append(f"largest real part with the yaw slot shut: {np.max(eig_shut.real):.4f} 1/s")
    return DesignPoint(V, alpha0, spool, c_trim, K, eig_inner, eig_outer, rho, notes)


def _shown(ssp) -> str:
    """The SSP a schedule was designed on, as the schedule records it: relative to the
    checkout when inside it (so a tracked schedule does not carry a machine's path), else
    only its file name."""
    from ..resources import CHECKOUT

    path = Path(ssp).resolve()
    try:
        return path.relative_to(CHECKOUT).as_posix()
    except ValueError:
        return path.name


def design(
    ssp,
    variant: str | None = None,
    speeds=DESIGN_SPEEDS_M_S,
    loops: OuterLoops | None = None,
    log=print,
) -> tuple[dict, list[DesignPoint]]:
    """The gain schedule (JSON-ready dict) and the design points."""
    from ..master.system import CoSimSystem

    loops = loops or OuterLoops()
    pts = []
    with CoSimSystem(ssp, variant) as system:
        system.initialize()
        r_dead = float(system.get("coflow_map.r_dead"))
        r_max = float(system.get("coflow_map.r_max"))
        for V in speeds:
            p = design_point(system, float(V), loops, r_dead)
            log(
                f"  V = {V:6.1f} m/s: slowest closed-loop root {-p.margin:+.3f} 1/s "
                f"(outer loops closed), sampled spectral radius {p.rho_sampled:.4f} "
                f"at {CONTROL_STEP_S} s"
            )
            pts.append(p)
    schedule = {
        "version": SCHEDULE_VERSION,
        "error_states": list(ERROR_STATES),
        "channels": list(CHANNELS),
        "r_dead": r_dead,
        "r_max": r_max,
        "s_idle": S_IDLE,
        "throttle_limits": [0.0, 1.0],
        "design": {
            "method": "continuous LQR on the FMU system's linearisation (ftv.autopilot.design)",
            "ssp": _shown(ssp),
            "variant": variant or "default",
            "weights_max_deviation_SI": dict(WEIGHTS),
            "altitude_m": 0.0,
        },
        "points": [
            {"V": p.V, "alpha": p.alpha, "spool": p.spool, "c_trim": p.c_trim,
             "K": p.K.tolist(), "margin_1_s": p.margin, "rho_sampled": p.rho_sampled}
            for p in pts
        ],
    }  # fmt: skip
    return schedule, pts


def schedule_json(schedule: dict) -> str:
    """Compact, deterministic JSON (gains rounded to 12 significant digits)."""

    def rnd(x):
        if isinstance(x, float):
            return float(f"{x:.12g}")
        if isinstance(x, list):
            return [rnd(v) for v in x]
        if isinstance(x, dict):
            return {k: rnd(v) for k, v in x.items()}
        return x

    return json.dumps(rnd(schedule), separators=(",", ":"), sort_keys=True)


def write_design(
    ssp, out: str | Path, variant: str | None = None, data: str | Path | None = None, log=print
) -> list[DesignPoint]:
    """Design and write the parameter set ``out`` (and, if given, the same schedule as the
    JSON ``data`` file the Autopilot FMU carries as its start value)."""
    from .ssp import write_autopilot_ssv

    schedule, pts = design(ssp, variant, log=log)
    text = schedule_json(schedule)
    if data is not None:  # the shipped schedule is tracked: ftv.ssp.generated
        write_generated(Path(data), (text + "\n").encode("utf-8"), GAINS)
    # (after the data: the set binds gain_schedule only for a schedule the FMU does not carry)
    write_autopilot_ssv(Path(out), text, OuterLoops())
    return pts
