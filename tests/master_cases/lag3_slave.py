"""An FMI 3.0 co-simulation FMU (pythonfmu3) of the master's tests: the first-order lag of
``stiff_lag_slave.py`` (FMI 2.0, ftv's FtvSlave), written against pythonfmu3 alone:

    y' = (k u - y) / tau,   y(0) = y0,

advanced exactly over a communication step for the input held (zero-order hold):
y(t + h) = k u + (y(t) - k u) exp(-h / tau); the same formula as the FMI 2.0 lag, so a
system with one gives the other's numbers bit for bit. It also has an Int32 and a
Boolean parameter (``n_hold``, ``frozen``; pythonfmu3 0.3.4 cannot build an Enumeration:
its get_int64 asks the variable for array dimensions it lacks) and ``stop_at``: the step
that reaches it returns ``terminateSimulation``.

* ``frozen`` true: the state holds (y(t + h) = y(t));
* ``n_hold`` > 0: the step is taken as ``n_hold`` exact sub-steps (the same result to
  rounding: exp(-h/tau) = exp(-h/(n tau))^n).
"""

import math

from pythonfmu3 import (
    Boolean,
    DefaultExperiment,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3StepResult,
    Fmi3Variability,
    Int32,
    Unit,
)

_PARAMETER = {"causality": Fmi3Causality.parameter, "variability": Fmi3Variability.tunable}


class FtvLag3(Fmi3Slave):
    """First-order lag y' = (k u - y)/tau (FMI 3.0 test fixture of the master)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "First-order lag y' = (k u - y)/tau (FMI 3.0 test fixture)"
        self.author = "ftv"
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=0.001)
        self.u, self.k, self.tau, self.y0, self.y = 0.0, 1.0, 0.005, 0.0, 0.0
        self.stop_at = 1e30
        self.n_hold, self.frozen = 0, False
        self.time = 0.0
        self.register_units([Unit("s", s=1), Unit("1")])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, unit="s",
                                       variability=Fmi3Variability.continuous))  # fmt: skip
        self.register_variable(Float64("u", causality=Fmi3Causality.input, start=0.0, unit="1",
                                       variability=Fmi3Variability.continuous))  # fmt: skip
        self.register_variable(Float64("k", start=1.0, unit="1", **_PARAMETER))
        self.register_variable(Float64("tau", start=0.005, unit="s", **_PARAMETER))
        self.register_variable(Float64("y0", start=0.0, unit="1", **_PARAMETER))
        self.register_variable(Float64("stop_at", start=1e30, unit="s", **_PARAMETER))
        self.register_variable(Int32("n_hold", start=0, **_PARAMETER))
        self.register_variable(Boolean("frozen", start=False, **_PARAMETER))
        self.register_variable(Float64("y", causality=Fmi3Causality.output, unit="1",
                                       variability=Fmi3Variability.continuous))  # fmt: skip

    def enter_initialization_mode(self):
        self.y = self.y0

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, current_time: float, step_size: float) -> Fmi3StepResult:
        self.time = current_time + step_size
        if not self.frozen:
            target = self.k * self.u
            n = max(self.n_hold, 1)
            for _ in range(n):
                self.y = target + (self.y - target) * math.exp(-(step_size / n) / self.tau)
        return Fmi3StepResult(terminateSimulation=self.time >= self.stop_at)
