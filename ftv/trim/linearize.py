"""Linear model of the composed system at a trim point, and its flight-mechanics modes.

``linearize(plant, result)`` differentiates the plant (``ftv.trim.plant.Plant``: the
composed FMU system in initialization mode, or the monolithic ``CTATPlant``) at a trim
point by central finite differences::

    x' = f(x, u)  ->  d(x')/dt = A dx + B du,   A = df/dx (12 x 12),  B = df/du (12 x 5)

States in the rigid-body order ``STATE_NAMES`` (u v w p q r phi theta psi p_N p_E h, SI,
rad); inputs ``CONTROL_NAMES`` (throttle_L, throttle_R, ms_pitch_L, ms_pitch_R, ms_yaw).

What the columns mean
---------------------
- **Throttle columns are quasi-steady.** The plants hold the engine spools at the steady
  speed of the throttle (``engine.start_steady``), so ``B[:, throttle_*]`` is the effect
  of a throttle change once the spool has settled, not the instantaneous one (which is
  zero: thrust follows the spool with the lag ``tau = engine.tau_spool``, 0.8 s).
  ``include_spools=True`` appends the two spool speeds N_L, N_R (fractions of Nmax) as
  states: ``dN/dt = (N_cmd(throttle) - N)/tau``, and ``df/dN = B_thr / (dN_cmd/dthrottle)``
  (throttle acts on the airframe only through the spool speed), so the throttle moves only
  the spool rows: ``B[N, throttle] = (dN_cmd/dthrottle)/tau``.
- **Secondary-flow commands in the dead zone.** The co-flow map turns no jet for
  ``|r| < r_dead`` (seed Fig. 11), so at ``ms_yaw = 0`` the true derivative is 0. With
  ``dead_zone="edge"`` (default) such a column is differentiated in the trim solver's
  dead-zone-free coordinate ``r = sign(s) (r_dead + |s|)``: the central difference
  ``[f(r_dead + h) - f(-(r_dead + h))] / 2h`` is the effect per unit of command beyond the
  dead zone (even effects, thrust ratio and bleed of ``|ms|``, cancel). Its error is O(h)
  (the map is ``s (c1 + a2 |s|)`` in s), hence the smaller step. ``dead_zone="physical"``
  keeps the zero column.
- The ``p_N``, ``p_E`` (and ``psi``) columns are zero: nothing depends on position or
  heading (no wind). They stay in A; the modal analysis drops them, and ``h`` (whose
  density coupling gives a slow height mode), using [u v w p q r phi theta].

Steps (step study, ``step_study``; cruise 80 m/s, both plants agree to the last bit)
--------------------------------------------------------------------------------------
Central-difference columns were compared over steps 1e-9 ... 1e-1 (times the scale
below). The change between consecutive steps was smallest (1e-11 ... 1e-10 relative:
truncation ~ h^2 on one side, rounding and the engine cycle's table interpolation ~ 1/h on
the other) around ``1e-5 x scale``; scales: V for u, v, w; 1 rad/s for p, q, r; 1 rad for
angles; 1 m for p_N, p_E; 1e4 m for h (density scale height); 1 for the controls. So
``h_j = 1e-5 scale_j`` (0.1 m for altitude), and 1e-7 for a dead-zone-edge column.
Every linearization also evaluates the columns at 2h (Richardson check): ``A_err``,
``B_err`` hold ``|D(h) - D(2h)|``, about 3x the truncation error of D(h) (plus rounding);
a column whose relative discrepancy exceeds ``KINK_TOL`` (a kink of a map within 2h, e.g.
a control at a saturation) is named in ``notes``.

Modes
-----
``modal_analysis(model)`` takes the eigenvalues of the reduced A (8 states [u v w p q r phi
theta]), splits them into longitudinal and lateral by the participation factors
``p_ki = |l_ki r_ki|`` (left/right eigenvectors, invariant under state scaling) and names
them: short period (the faster longitudinal pair, w and q), phugoid (the slower one, u and
theta), roll (real, p), spiral (real, slow, phi and r), Dutch roll (complex, v and r). A
pair that splits into two real roots is reported as "short period (real)", "phugoid
(real)" or "Dutch roll (real)"; a complex roll-spiral pair as "roll-spiral (coupled)".
Where the modes do not split 4 + 4 (in a banked turn the phugoid and the spiral couple),
a mode with a longitudinal share in (0.25, 0.75) is "<longitudinal>-<lateral> (coupled)",
e.g. "phugoid-spiral (coupled)". The decoupled 4 x 4 blocks' eigenvalues (longitudinal
[u w q theta], lateral [v p r phi]) are reported as well (equal to the 8-state ones in
wings-level flight). ``include_altitude=True`` keeps h: the density gradient couples it to
the speed (a slow real "height" root appears and the phugoid roots move; these are the
roots a flight from the trim point shows, since the FMUs' atmosphere varies with h).

For an eigenvalue ``lambda``: ``omega_n = |lambda|`` (rad/s), ``zeta = -Re(lambda)/|lambda|``
(+-1 for a real root), period ``2 pi / |Im lambda|`` (oscillatory only), time to half
(stable) or double (unstable) amplitude ``ln 2 / |Re lambda|`` (s), and, for a real root,
the time constant ``1/|lambda|``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..core.models.rigid_body import STATE_NAMES
from .plant import CONTROL_NAMES, PlantError
from .solver import TrimResult

#: relative step (times the variable's scale, module docstring)
REL_STEP = 1e-5
DEAD_ZONE_STEP = 1e-7
#: scale of each variable for the steps (SI)
SCALES = {
    "p": 1.0, "q": 1.0, "r": 1.0, "phi": 1.0, "theta": 1.0, "psi": 1.0,
    "p_N": 1.0, "p_E": 1.0, "h": 1e4,
    **{n: 1.0 for n in CONTROL_NAMES},
}  # fmt: skip
#: relative |D(h) - D(2h)| above which a column is reported as crossing a kink
KINK_TOL = 1e-6
SPOOL_NAMES = ("spool_L", "spool_R")
#: the reduced sets of the modal analysis (indices into STATE_NAMES)
REDUCED = ("u", "v", "w", "p", "q", "r", "phi", "theta")
LONGITUDINAL = ("u", "w", "q", "theta")
LATERAL = ("v", "p", "r", "phi")


class LinearizeError(ValueError):
    """A linearization that cannot be done as asked (message names the cause and fix)."""


@dataclass
class LinearModel:
    """x' = A dx + B du about a trim point (SI, rad). ``A``: (n, n), ``B``: (n, 5), n = 12
    (14 with the spool states). ``A_err``/``B_err``: |D(h) - D(2h)| of each entry (a
    bound of the finite-difference error), None without the Richardson check."""

    A: np.ndarray
    B: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray
    xdot0: np.ndarray
    A_err: np.ndarray | None
    B_err: np.ndarray | None
    steps: dict[str, float]
    phase: str
    V_m_s: float
    notes: list[str] = field(default_factory=list)
    evaluations: int = 0
    wall_s: float = 0.0

    def index(self, names) -> list[int]:
        """Indices of state names (``LinearizeError`` for an unknown one)."""
        out = []
        for n in names:
            if n not in self.state_names:
                raise LinearizeError(f"state {n!r} is not in the model {self.state_names}")
            out.append(self.state_names.index(n))
        return out

    def sub(self, names) -> np.ndarray:
        """The block of A on the given states (rows and columns)."""
        i = self.index(names)
        return self.A[np.ix_(i, i)]

    def response(self, dx0, times) -> np.ndarray:
        """Free response dx(t) = expm(A t) dx0 at ``times`` (s): array (len(times), n)."""
        dx0 = np.asarray(dx0, dtype=float)
        return np.array([scipy.linalg.expm(self.A * t) @ dx0 for t in np.asarray(times)])


@dataclass
class Mode:
    """One mode (a complex pair is one mode; ``eigenvalue`` has Im >= 0). SI units."""

    name: str
    group: str  #: "longitudinal", "lateral" or "coupled"
    eigenvalue: complex  #: 1/s (real part), rad/s (imaginary part)
    omega_n_rad_s: float
    zeta: float
    omega_d_rad_s: float
    period_s: float | None  #: None for a real root
    time_constant_s: float | None  #: 1/|lambda| of a real root, else None
    t_half_s: float | None  #: ln2/|Re| if stable, else None
    t_double_s: float | None  #: ln2/|Re| if unstable, else None
    stable: bool
    longitudinal_share: float  #: participation of u, w, q, theta (and h) (0..1)
    participation: dict[str, float]  #: over the analysed states, sums to 1

    @property
    def oscillatory(self) -> bool:
        return self.period_s is not None


@dataclass
class ModalAnalysis:
    """Modes of a LinearModel (``modal_analysis``)."""

    modes: list[Mode]
    states: tuple[str, ...]  #: the reduced set analysed
    eigenvalues: np.ndarray  #: of the reduced A (on ``states``)
    eigenvalues_longitudinal: np.ndarray  #: of the 4 x 4 block on LONGITUDINAL
    eigenvalues_lateral: np.ndarray  #: of the 4 x 4 block on LATERAL
    eigenvalues_full: np.ndarray  #: of the whole A (zeros of p_N, p_E, psi; height mode)

    def by_name(self, name: str) -> list[Mode]:
        return [m for m in self.modes if m.name == name]


# ---------------------------------------------------------------------------------------
def default_steps(result: TrimResult) -> dict[str, float]:
    """The finite-difference step of each variable (module docstring)."""
    V = max(float(result.condition.V), 1.0)
    steps = {n: REL_STEP * SCALES.get(n, V) for n in STATE_NAMES}
    for n in ("u", "v", "w"):
        steps[n] = REL_STEP * V
    steps.update({n: REL_STEP * SCALES[n] for n in CONTROL_NAMES})
    return steps


def _eval(plant, x, controls) -> np.ndarray:
    return np.asarray(plant.evaluate(list(map(float, x)), dict(controls)).xdot, dtype=float)


class _Differ:
    """Central differences of the plant's xdot at (x0, u0), one variable at a time."""

    def __init__(self, plant, x0, c0, dead_zone: str):
        self.plant, self.x0, self.c0 = plant, np.asarray(x0, float), dict(c0)
        self.dead_zone = dead_zone
        self.evaluations = 0
        self.notes: list[str] = []
        self._f0 = None

    def f(self, name: str, value: float) -> np.ndarray:
        self.evaluations += 1
        if name in STATE_NAMES:
            x = self.x0.copy()
            x[STATE_NAMES.index(name)] = value
            return _eval(self.plant, x, self.c0)
        c = dict(self.c0)
        c[name] = value
        return _eval(self.plant, self.x0, c)

    def f0(self) -> np.ndarray:
        if self._f0 is None:
            self._f0 = self.f(STATE_NAMES[0], self.x0[0])
        return self._f0

    def value(self, name: str) -> float:
        return float(self.x0[STATE_NAMES.index(name)] if name in STATE_NAMES else self.c0[name])

    def in_dead_zone(self, name: str, h: float) -> bool:
        if not name.startswith("ms_") or self.dead_zone != "edge":
            return False
        r0 = float(self.plant.dead_zone(name))
        return r0 > 0.0 and abs(self.value(name)) <= r0 + 2.0 * h

    def derivative(self, name: str, h: float) -> np.ndarray:
        """d(xdot)/d(name) with step h: central; one-sided (second order) where the plant
        refuses one side (a control at its limit)."""
        v = self.value(name)
        if self.in_dead_zone(name, h):
            r0 = float(self.plant.dead_zone(name))
            return (self.f(name, r0 + h) - self.f(name, -(r0 + h))) / (2.0 * h)
        try:
            fp = self.f(name, v + h)
        except PlantError:
            fp = None
        try:
            fm = self.f(name, v - h)
        except PlantError:
            fm = None
        if fp is not None and fm is not None:
            return (fp - fm) / (2.0 * h)
        if fp is None and fm is None:
            raise LinearizeError(
                f"the plant fails on both sides of {name} = {v:.6g} (step {h:.3g}); "
                "linearize at a trim point inside the components' ranges"
            )
        sgn = 1.0 if fp is not None else -1.0
        f1 = fp if fp is not None else fm
        f2 = self.f(name, v + 2.0 * sgn * h)
        note = f"{name}: one-sided difference (the plant refuses {name} = {v - sgn * h:.6g})"
        if note not in self.notes:
            self.notes.append(note)
        return sgn * (-3.0 * self.f0() + 4.0 * f1 - f2) / (2.0 * h)


def _checked_steps(result: TrimResult, dead_zone: str, steps) -> dict[str, float]:
    """The steps of every variable (defaults, then ``steps``), once the request is checked:
    a converged trim, a known dead-zone treatment, positive finite steps."""
    if dead_zone not in ("edge", "physical"):
        raise LinearizeError(f"dead_zone={dead_zone!r}: choose 'edge' or 'physical'")
    if not result.converged:
        raise LinearizeError(
            f"the {result.phase} trim did not converge ({result.message or 'no message'}); "
            "linearize a converged trim point"
        )
    st = default_steps(result)
    for k, v in (steps or {}).items():
        if k not in st:
            raise LinearizeError(f"step for {k!r}: not a state or control {list(st)}")
        if not (v > 0.0 and math.isfinite(v)):
            raise LinearizeError(f"step for {k!r} = {v!r} must be a positive number")
        st[k] = float(v)
    return st


def _dead_zone_steps(d: _Differ, st: dict[str, float], controls: dict[str, float]) -> None:
    """A control in the co-flow dead zone: a step that stays beyond the edge (noted)."""
    for n in CONTROL_NAMES:
        if d.in_dead_zone(n, st[n]):
            st[n] = min(st[n], DEAD_ZONE_STEP)
            d.notes.append(
                f"{n} = {controls[n]:.3g} is in the co-flow dead zone (|r| <= "
                f"{d.plant.dead_zone(n):.4g}): its column is the effect per unit command "
                "beyond the dead-zone edge (dead_zone='edge')"
            )


def _columns(d: _Differ, names, st: dict[str, float], richardson: bool):
    """The columns d(xdot)/d(name) and, with ``richardson``, their change from step h to
    2h (a kink or saturation of a component map within the step is noted)."""
    D = np.empty((12, len(names)))
    E = np.zeros((12, len(names))) if richardson else None
    for j, n in enumerate(names):
        D[:, j] = d.derivative(n, st[n])
        if richardson:
            D2 = d.derivative(n, 2.0 * st[n])
            E[:, j] = np.abs(D[:, j] - D2)
            scale = max(np.max(np.abs(D[:, j])), 1e-300)
            if np.max(E[:, j]) > KINK_TOL * scale and not d.in_dead_zone(n, st[n]):
                d.notes.append(
                    f"{n}: the columns at steps {st[n]:.3g} and {2 * st[n]:.3g} differ by "
                    f"{np.max(E[:, j]) / scale:.2g} (relative): a kink or saturation of a "
                    "component map lies within the step"
                )
    return D, E


def linearize(
    plant,
    result: TrimResult,
    include_spools: bool = False,
    steps: dict[str, float] | None = None,
    richardson: bool = True,
    dead_zone: str = "edge",
) -> LinearModel:
    """A, B of ``plant`` at the trim ``result`` by central finite differences (module
    docstring: the quasi-steady throttle columns, the dead-zone columns, the steps).

    ``include_spools``: append the spool speeds N_L, N_R as states (needs an ``FMUPlant``
    or a ``CTATPlant``: the spool speed and ``tau`` are read from the engine).
    ``steps``: overrides of the per-variable steps (SI); ``richardson``: also difference at
    2h and report the discrepancy (``A_err``, ``B_err``, ``notes``); ``dead_zone``:
    "edge" or "physical". The plant is left evaluated at the trim point.
    """
    st = _checked_steps(result, dead_zone, steps)
    t0 = time.perf_counter()
    x0 = np.asarray(result.state, dtype=float)
    controls = {n: float(result.controls.get(n, 0.0)) for n in CONTROL_NAMES}
    d = _Differ(plant, x0, controls, dead_zone)
    _dead_zone_steps(d, st, controls)
    A, A_err = _columns(d, STATE_NAMES, st, richardson)
    B, B_err = _columns(d, CONTROL_NAMES, st, richardson)
    xdot0 = np.asarray(plant.evaluate(list(x0), dict(controls)).xdot, dtype=float)
    d.evaluations += 1
    names = tuple(STATE_NAMES)
    notes = [
        "throttle columns are quasi-steady: the spools are held at the throttle's steady "
        "speed (engine.start_steady); the spool lag is not in A"
        if not include_spools
        else "spool speeds N_L, N_R are states (first-order lag tau); throttle acts on them"
    ]
    notes += d.notes
    if include_spools:
        A, B, A_err, B_err, x0, xdot0 = _append_spools(
            plant, controls, x0, xdot0, A, B, A_err, B_err
        )
        d.evaluations += 4
        names = names + SPOOL_NAMES
    plant.evaluate(list(result.state), dict(controls))  # leave the plant at the trim point
    return LinearModel(
        A=A,
        B=B,
        state_names=names,
        input_names=tuple(CONTROL_NAMES),
        x0=x0,
        u0=np.array([controls[n] for n in CONTROL_NAMES]),
        xdot0=xdot0,
        A_err=A_err,
        B_err=B_err,
        steps=st,
        phase=result.phase,
        V_m_s=float(result.condition.V),
        notes=notes,
        evaluations=d.evaluations + 1,
        wall_s=time.perf_counter() - t0,
    )


def spool_properties(plant, x, controls: dict[str, float]) -> tuple[list, list, float]:
    """(N at the trim [L, R], dN_cmd/dthrottle [L, R], tau_spool_s) of the plant's engine
    (an FMUPlant's system or a CTATPlant's model)."""
    system = getattr(plant, "system", None)
    model = getattr(plant, "model", None)
    if system is not None and hasattr(system, "get"):
        if not system.get("engine.start_steady"):
            raise LinearizeError(
                "engine.start_steady is off: the plant does not hold the spools at the "
                "throttle's steady speed, so the throttle columns are not quasi-steady; "
                "set engine.start_steady = true"
            )
        tau = float(system.get("engine.tau_spool"))
        N, gain = [], []
        for s in ("L", "R"):
            name = f"throttle_{s}"
            h = 1e-4 if controls[name] + 1e-4 <= 1.0 else -1e-4
            plant.evaluate(list(x), {**controls, name: controls[name] + h})
            Np = float(system.get(f"engine.spool_{s}"))
            plant.evaluate(list(x), dict(controls))
            N0 = float(system.get(f"engine.spool_{s}"))
            N.append(N0)
            gain.append((Np - N0) / h)  # N_cmd is affine in the throttle: exact
        return N, gain, tau
    if model is not None and hasattr(model, "jet"):
        jet = model.jet
        N = [jet.N_cmd(controls["throttle_L"]), jet.N_cmd(controls["throttle_R"])]
        g = 1.0 - jet.idle_fraction
        return N, [g, g], float(jet.tau_spool_s)
    raise LinearizeError(
        f"include_spools: the plant {type(plant).__name__} exposes no engine (an FMUPlant's "
        "system or a CTATPlant's model); linearize without include_spools"
    )


def _append_spools(plant, controls, x0, xdot0, A, B, A_err, B_err):
    """A, B (and errors) with the spool speeds N_L, N_R appended as states 12, 13."""
    N, gain, tau = spool_properties(plant, x0, controls)
    iL, iR = CONTROL_NAMES.index("throttle_L"), CONTROL_NAMES.index("throttle_R")
    n, m = 14, B.shape[1]
    A2 = np.zeros((n, n))
    A2[:12, :12] = A
    # throttle acts on the airframe only through the spool speed: df/dN = B_thr / N_cmd'
    A2[:12, 12] = B[:, iL] / gain[0]
    A2[:12, 13] = B[:, iR] / gain[1]
    A2[12, 12] = A2[13, 13] = -1.0 / tau
    B2 = np.zeros((n, m))
    B2[:12] = B
    B2[:12, [iL, iR]] = 0.0
    B2[12, iL] = gain[0] / tau
    B2[13, iR] = gain[1] / tau
    A_err2 = B_err2 = None
    if A_err is not None:
        A_err2 = np.zeros((n, n))
        A_err2[:12, :12] = A_err
        A_err2[:12, 12] = B_err[:, iL] / abs(gain[0])
        A_err2[:12, 13] = B_err[:, iR] / abs(gain[1])
        B_err2 = np.zeros((n, m))
        B_err2[:12] = B_err
        B_err2[:12, [iL, iR]] = 0.0
    return A2, B2, A_err2, B_err2, np.r_[x0, N], np.r_[xdot0, 0.0, 0.0]


# ---------------------------------------------------------------------------------------
def step_study(plant, result: TrimResult, exponents=range(-9, 0)) -> dict[str, list]:
    """For each state and control: [(step, relative change of the column from the next
    larger step)] over steps ``10**e x scale`` (how ``REL_STEP`` was chosen)."""
    x0 = np.asarray(result.state, dtype=float)
    controls = {n: float(result.controls.get(n, 0.0)) for n in CONTROL_NAMES}
    d = _Differ(plant, x0, controls, "edge")
    V = max(float(result.condition.V), 1.0)
    out: dict[str, list] = {}
    for n in (*STATE_NAMES, *CONTROL_NAMES):
        scale = V if n in ("u", "v", "w") else SCALES[n]
        hs = [10.0**e * scale for e in exponents]
        cols = [d.derivative(n, h) for h in hs]
        rows = []
        for k in range(len(hs) - 1):
            ref = max(np.max(np.abs(cols[k + 1])), 1e-300)
            rows.append((hs[k], float(np.max(np.abs(cols[k] - cols[k + 1])) / ref)))
        out[n] = rows
    plant.evaluate(list(result.state), dict(controls))
    return out


# ---------------------------------------------------------------------------------------
def _mode(name, group, lam, part, long_share) -> Mode:
    lam = complex(lam)
    if lam.imag < 0:
        lam = lam.conjugate()
    sigma, wd = lam.real, lam.imag
    wn = abs(lam)
    zeta = -sigma / wn if wn > 0 else 0.0
    osc = wd > 0.0
    t2 = math.log(2.0) / abs(sigma) if sigma != 0.0 else None
    return Mode(
        name=name,
        group=group,
        eigenvalue=lam,
        omega_n_rad_s=wn,
        zeta=zeta,
        omega_d_rad_s=wd,
        period_s=2.0 * math.pi / wd if osc else None,
        time_constant_s=None if osc or wn == 0.0 else 1.0 / wn,
        t_half_s=t2 if sigma < 0 else None,
        t_double_s=t2 if sigma > 0 else None,
        stable=sigma < 0,
        longitudinal_share=float(long_share),
        participation={k: float(v) for k, v in part.items()},
    )


def _groups(lams, P, names):
    """Roots as modes: a conjugate pair (one entry, Im > 0) or a real root; "P": the
    participation of each state (dict)."""
    used = set()
    out = []
    order = np.argsort(-np.abs(lams))
    for i in order:
        if i in used:
            continue
        used.add(i)
        lam = lams[i]
        if abs(lam.imag) > 1e-9 * max(1.0, abs(lam)):
            # its conjugate: the closest unused root to conj(lam)
            rest = [k for k in range(len(lams)) if k not in used]
            k = min(rest, key=lambda k: abs(lams[k] - lam.conjugate()))
            used.add(k)
            part = dict(zip(names, 0.5 * (P[:, i] + P[:, k]), strict=True))
            out.append({"lam": lam, "P": part, "n": 2})
        else:
            part = dict(zip(names, P[:, i], strict=True))
            out.append({"lam": complex(lam.real, 0.0), "P": part, "n": 1})
    return out


def _share(g, names) -> float:
    return float(sum(g["P"].get(n, 0.0) for n in names))


def _name_longitudinal(gs) -> dict[int, str]:
    """Short period / phugoid (module docstring) for the longitudinal modes."""
    names: dict[int, str] = {}
    osc = sorted([g for g in gs if g["n"] == 2], key=lambda g: -abs(g["lam"]))
    real = sorted([g for g in gs if g["n"] == 1], key=lambda g: -abs(g["lam"]))

    def fast(g) -> bool:  # short-period character: w and q rather than u and theta
        return _share(g, ("w", "q")) >= _share(g, ("u", "theta"))

    if len(osc) == 2:
        names[id(osc[0])], names[id(osc[1])] = "short period", "phugoid"
    elif len(osc) == 1:
        sp = fast(osc[0])
        names[id(osc[0])] = "short period" if sp else "phugoid"
        for g in real:
            names[id(g)] = "phugoid (real)" if sp else "short period (real)"
    elif len(real) == 4:
        for k, g in enumerate(real):
            names[id(g)] = "short period (real)" if k < 2 else "phugoid (real)"
    for g in osc + real:
        if id(g) not in names:
            names[id(g)] = ("short period" if fast(g) else "phugoid") + (
                "" if g["n"] == 2 else " (real)"
            )
    return names


def _name_lateral(gs) -> dict[int, str]:
    """Roll / spiral / Dutch roll (module docstring) for the lateral modes."""
    names: dict[int, str] = {}
    osc = sorted([g for g in gs if g["n"] == 2], key=lambda g: -_share(g, ("v", "r")))
    real = sorted([g for g in gs if g["n"] == 1], key=lambda g: -abs(g["lam"]))
    dutch = [g for g in osc if _share(g, ("v", "r")) >= _share(g, ("p", "phi"))][:1]
    for g in osc:
        names[id(g)] = "Dutch roll" if g in dutch else "roll-spiral (coupled)"
    if not dutch and len(real) == 4:  # everything real: slowest = spiral, most p = roll
        spiral = real[-1]
        roll = max(real[:-1], key=lambda g: _share(g, ("p",)))
        for g in real:
            names[id(g)] = "spiral" if g is spiral else "roll" if g is roll else "Dutch roll (real)"
    elif len(osc) == 1 and not dutch:  # a roll-spiral pair: the reals are the Dutch roll
        for g in real:
            names[id(g)] = "Dutch roll (real)"
    elif len(real) == 2:
        names[id(real[0])], names[id(real[1])] = "roll", "spiral"
    for g in real:
        if id(g) not in names:
            names[id(g)] = "roll" if _share(g, ("p",)) >= _share(g, ("phi",)) else "spiral"
    return names


def _name_coupled(g) -> str:
    lon = "short period" if _share(g, ("w", "q")) >= _share(g, ("u", "theta")) else "phugoid"
    sh = {"Dutch roll": _share(g, ("v", "r")), "roll": _share(g, ("p",)),
          "spiral": _share(g, ("phi",))}  # fmt: skip
    lat = max(sh, key=sh.get)
    return f"{lon}-{lat} (coupled)"


#: a mode with a longitudinal share within (COUPLED, 1 - COUPLED) is called coupled when the
#: modes do not split 4 + 4 into longitudinal and lateral
COUPLED = 0.25
_GROUP_RANK = {"longitudinal": 0, "coupled": 1, "lateral": 2}


def modal_analysis(model: LinearModel, include_altitude: bool = False) -> ModalAnalysis:
    """Eigenvalues and named modes of the reduced A (module docstring).

    Each mode's longitudinal share (participation of u, w, q, theta) sorts it: >= 0.5
    longitudinal, else lateral; when that does not give 4 + 4 roots (a turn couples the
    phugoid and the spiral) the modes with a share in (0.25, 0.75) are "coupled" and are
    named after their strongest longitudinal and lateral characters.

    ``include_altitude``: keep h in the reduced set (9 states): the density gradient couples
    it to the speed, which moves the phugoid roots and adds a slow real root, named
    "height" (the real longitudinal root with the largest h participation).
    """
    states = REDUCED + (("h",) if include_altitude else ())
    longitudinal = LONGITUDINAL + (("h",) if include_altitude else ())
    Ar = model.sub(states)
    lams, vl, vr = scipy.linalg.eig(Ar, left=True, right=True)
    P = np.abs(vl.conj() * vr)  # participation factors p_ki = |l_ki r_ki|
    P = P / P.sum(axis=0, keepdims=True)
    gs = _groups(lams, P, states)
    n_long = len(longitudinal)
    for g in gs:
        g["long"] = _share(g, longitudinal)
        g["group"] = "longitudinal" if g["long"] >= 0.5 else "lateral"
    if sum(g["n"] for g in gs if g["group"] == "longitudinal") != n_long:
        for g in gs:
            if COUPLED < g["long"] < 1.0 - COUPLED:
                g["group"] = "coupled"
    lon = [g for g in gs if g["group"] == "longitudinal"]
    names: dict[int, str] = {}
    if include_altitude:
        real = [g for g in lon if g["n"] == 1]
        if real:
            height = max(real, key=lambda g: g["P"]["h"])
            names[id(height)] = "height"
            lon = [g for g in lon if g is not height]
    names.update(_name_longitudinal(lon))
    names.update(_name_lateral([g for g in gs if g["group"] == "lateral"]))
    names.update({id(g): _name_coupled(g) for g in gs if g["group"] == "coupled"})
    modes = [_mode(names[id(g)], g["group"], g["lam"], g["P"], g["long"]) for g in gs]
    modes.sort(key=lambda m: (_GROUP_RANK[m.group], -m.omega_n_rad_s))
    return ModalAnalysis(
        modes=modes,
        states=states,
        eigenvalues=lams,
        eigenvalues_longitudinal=np.linalg.eigvals(model.sub(LONGITUDINAL)),
        eigenvalues_lateral=np.linalg.eigvals(model.sub(LATERAL)),
        eigenvalues_full=np.linalg.eigvals(model.A),
    )


def modes_table(model: LinearModel | ModalAnalysis, include_altitude: bool = False) -> list[dict]:
    """The modes as JSON-ready rows, units in the keys (None: not applicable, e.g. the
    period of a real root or the time to double of a stable mode)."""
    ma = model if isinstance(model, ModalAnalysis) else modal_analysis(model, include_altitude)
    rows = []
    for m in ma.modes:
        dom = sorted(m.participation, key=lambda k: -m.participation[k])[:2]
        rows.append(
            {
                "mode": m.name,
                "group": m.group,
                "eigenvalue_real_1_s": m.eigenvalue.real,
                "eigenvalue_imag_rad_s": m.eigenvalue.imag,
                "omega_n_rad_s": m.omega_n_rad_s,
                "zeta": m.zeta,
                "omega_d_rad_s": m.omega_d_rad_s,
                "period_s": m.period_s,
                "time_constant_s": m.time_constant_s,
                "t_half_s": m.t_half_s,
                "t_double_s": m.t_double_s,
                "stable": m.stable,
                "longitudinal_share": m.longitudinal_share,
                "dominant_states": dom,
            }
        )
    return rows


def format_modes(model: LinearModel | ModalAnalysis, include_altitude: bool = False) -> str:
    """The modes table as text."""

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    lines = [
        f"{'mode':26s} {'eigenvalue':>24s} {'omega_n rad/s':>13s} {'zeta':>7s} "
        f"{'period s':>9s} {'t_half s':>9s} {'t_double s':>10s}  dominant"
    ]
    for r in modes_table(model, include_altitude):
        ev = f"{r['eigenvalue_real_1_s']:+.4f} {r['eigenvalue_imag_rad_s']:+.4f}j"
        lines.append(
            f"{r['mode']:26s} {ev:>24s} {r['omega_n_rad_s']:13.4f} {r['zeta']:7.3f} "
            f"{f(r['period_s'], '9.3f')} {f(r['t_half_s'], '9.3f')} "
            f"{f(r['t_double_s'], '10.3f')}  {','.join(r['dominant_states'])}"
        )
    return "\n".join(lines)
