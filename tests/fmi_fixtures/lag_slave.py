"""Test component for ftv.fmi: a first-order lag, which has a closed form.

    y' = (k u - y) / tau,  y(0) = y0

For an input held constant over a step (zero-order hold), the exact update is

    y(t + dt) = k u + (y(t) - k u) exp(-dt / tau)

which ``LagCore.advance`` applies, so for a constant input the FMU's output equals the
closed form ``k u + (y0 - k u) exp(-t / tau)`` to rounding.

``fail_mode`` makes the component raise on purpose (1: in step, 2: in outputs, 3: in
initialize), to test that the FMU turns a Python exception into fmi2Error; with the
environment variable FTV_TEST_LAG_SETUP_FAILS set, ``setup`` (instantiation) raises; the
module itself raises when imported under a name that contains the value of
FTV_TEST_LAG_IMPORT_FAILS (a model's component package, ``_ftvcomp_<Model>_``). An
input above 50 m/s logs a warning.
"""

import math
import os

from ftv.core.fmi.slave import Experiment, FtvSlave, Var

if os.environ.get("FTV_TEST_LAG_IMPORT_FAILS", "\0") in __name__:
    raise RuntimeError(f"FTV_TEST_LAG_IMPORT_FAILS: {__name__} fails at import (a test)")


class LagCore:
    """The physics: a first-order lag advanced exactly over a zero-order-hold step."""

    def __init__(self, tau_s: float, y0: float) -> None:
        self.tau_s = tau_s
        self.y = y0
        self.n_steps = 0

    def advance(self, u_eff: float, dt_s: float) -> None:
        """y(t+dt) = u + (y - u) exp(-dt/tau), exact for u constant over the step."""
        self.y = u_eff + (self.y - u_eff) * math.exp(-dt_s / self.tau_s)
        self.n_steps += 1


class Lag(FtvSlave):
    model_name = "FtvTestLag"
    description = "First-order lag y' = (k u - y)/tau (test fixture of ftv.fmi)"
    author = "ftv"
    default_experiment = Experiment(start=0.0, stop=2.0, step=0.01)
    state_exclude = ("table",)

    variables = (
        Var("u", "input", start=0.0, unit="m/s", range=(-100.0, 100.0),
            description="lag input (held constant over a step)"),
        Var("hold", "input", type=bool, start=False,
            description="true: the state is frozen during the step"),
        Var("k", "parameter", "tunable", start=1.0, unit="1", range=(0.0, 10.0),
            description="gain applied to the input"),
        Var("tau", "parameter", start=0.5, unit="s", range=(1e-6, None),
            description="time constant"),
        Var("y0", "parameter", start=0.0, unit="m/s", description="initial output"),
        Var("v_ref", "parameter", start=1.0, unit="m/s", range=(1e-9, None),
            description="reference speed of the angle output"),
        Var("fail_mode", "parameter", "tunable", type=int, start=0, range=(0, 3),
            description="0: none; raise on purpose in 1: step, 2: outputs, 3: initialize"),
        Var("label", "parameter", type=str, start="lag", description="a free text label"),
        Var("y", "output", unit="m/s", depends_on=(), initial_depends_on=("y0",),
            description="lag output (the state)"),
        Var("e", "output", unit="m/s", depends_on=("u",), initial_depends_on=("k", "y0"),
            description="k u - y, the lag's error (direct feed-through of u)"),
        Var("theta", "output", unit="rad", depends_on=(), initial_depends_on=("y0", "v_ref"),
            description="atan(y / v_ref), an angle (shown in deg)"),
        Var("n_steps", "output", type=int, depends_on=(), initial_depends_on=(),
            description="number of steps taken (internal, non-variable state)"),
        Var("holding", "output", type=bool, depends_on=("hold",),
            description="the hold input, fed through"),
    )  # fmt: skip

    def setup(self) -> None:
        if os.environ.get("FTV_TEST_LAG_SETUP_FAILS"):
            raise RuntimeError("setup fails on purpose")
        self.table = tuple(range(1000))  # a constant object, kept out of the FMU state

    def initialize(self, t0: float) -> None:
        if self.fail_mode == 3:
            raise RuntimeError("fail_mode 3: initialize raises on purpose")
        self.core = LagCore(self.tau, self.y0)

    def outputs(self, t: float) -> None:
        if self.fail_mode == 2:
            raise RuntimeError("fail_mode 2: outputs raises on purpose")
        self.y = self.core.y
        self.e = self.k * self.u - self.core.y
        self.theta = math.atan(self.core.y / self.v_ref)
        self.n_steps = self.core.n_steps
        self.holding = self.hold

    def step(self, t: float, dt: float) -> None:
        if self.fail_mode == 1:
            1.0 / 0.0  # noqa: B018 - a genuine Python exception, on purpose
        if abs(self.u) > 50.0:
            self.log_warning(f"input u = {self.u!r} m/s is above 50 m/s")
        if not self.hold:
            self.core.advance(self.k * self.u, dt)
