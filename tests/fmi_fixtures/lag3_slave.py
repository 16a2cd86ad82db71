"""Test component for the FMI 3.0 shim: a first-order lag written for pythonfmu3 directly.

    y' = (k u - y) / tau,  y(0) = y0

For an input held constant over a step (zero-order hold) the exact update is
``y(t + dt) = k u + (y(t) - k u) exp(-dt / tau)``, so for a constant input the FMU's output
equals the closed form ``k u + (y0 - k u) exp(-t / tau)`` to rounding.

``fail_mode`` makes it misbehave on purpose: 1 raises in do_step (a Python exception that
reaches pythonfmu3: fmi3Fatal there), 2 logs an error-status message in do_step and
returns normally (what the ftv slave base does with an exception: the shim must turn it
into fmi3Error). The FMU state holds the time and the lag's state (what pythonfmu3's
default state, the variables' values, would miss: the time is not settable).
The step uses numpy so that the FMU loads numpy's C extensions (the exit-order bug).
"""

import numpy as np
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Int32


class Lag3(Fmi3Slave):
    author = "ftv"
    description = "First-order lag y' = (k u - y)/tau (test fixture of the ftv FMI 3.0 shim)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.u = 0.0
        self.k = 1.0
        self.tau = 0.5
        self.y0 = 0.0
        self.fail_mode = 0
        self.y = 0.0
        self.register_variable(
            Float64(
                "time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous
            )
        )
        self.register_variable(Float64("u", causality=Fmi3Causality.input, start=0.0))
        self.register_variable(
            Float64(
                "k",
                causality=Fmi3Causality.parameter,
                variability=Fmi3Variability.tunable,
                start=1.0,
            )
        )
        self.register_variable(
            Float64(
                "tau",
                causality=Fmi3Causality.parameter,
                variability=Fmi3Variability.fixed,
                start=0.5,
            )
        )
        self.register_variable(
            Float64(
                "y0",
                causality=Fmi3Causality.parameter,
                variability=Fmi3Variability.fixed,
                start=0.0,
            )
        )
        self.register_variable(
            Int32(
                "fail_mode",
                causality=Fmi3Causality.parameter,
                variability=Fmi3Variability.tunable,
                start=0,
            )
        )
        self.register_variable(Float64("y", causality=Fmi3Causality.output))  # fmt: skip

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, current_time, step_size):
        if self.fail_mode == 1:
            raise RuntimeError("fail_mode 1: do_step raises on purpose")
        if self.fail_mode == 2:
            self.log("fail_mode 2: do_step logs an error on purpose", Fmi3Status.error)
            return True
        u_eff = self.k * self.u
        self.y = u_eff + (self.y - u_eff) * float(np.exp(-step_size / self.tau))
        self.time = current_time + step_size
        return True

    def _get_fmu_state(self):
        return {"time": self.time, "y": self.y, "u": self.u, "k": self.k}

    def _set_fmu_state(self, state):
        self.time, self.y, self.u, self.k = state["time"], state["y"], state["u"], state["k"]
