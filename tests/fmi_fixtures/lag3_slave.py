"""Test component for the FMI 3.0 shim: a first-order lag written for pythonfmu3 directly.

    y' = (k u - y) / tau,  y(0) = y0

For an input held constant over a step (zero-order hold) the exact update is
``y(t + dt) = k u + (y(t) - k u) exp(-dt / tau)``, so for a constant input the FMU's output
equals the closed form ``k u + (y0 - k u) exp(-t / tau)`` to rounding.

``fail_mode`` makes it misbehave on purpose: 1 raises in do_step (a Python exception that
reaches pythonfmu3: fmi3Fatal there), 2 logs an error-status message in do_step and
returns normally (what the ftv slave base does with an exception: the shim must turn it
into fmi3Error). The FMU state holds the time and the lag's state (what pythonfmu3's
default state, the variables' values, would miss: the time is not settable), and a
reference to ``STATE_TAG``, so that a test can count the live states.
The step uses numpy so that the FMU loads numpy's C extensions (the exit-order bug).
"""

import numpy as np
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Int32

STATE_TAG = "lag3-fmu-state"


class Lag3(Fmi3Slave):
    author = "ftv"
    description = "First-order lag y' = (k u - y)/tau (test fixture of the ftv FMI 3.0 shim)"

    # name, type, causality, variability (None: the default), start
    VARIABLES = (
        ("time", Float64, Fmi3Causality.independent, Fmi3Variability.continuous, 0.0),
        ("u", Float64, Fmi3Causality.input, None, 0.0),
        ("k", Float64, Fmi3Causality.parameter, Fmi3Variability.tunable, 1.0),
        ("tau", Float64, Fmi3Causality.parameter, Fmi3Variability.fixed, 0.5),
        ("y0", Float64, Fmi3Causality.parameter, Fmi3Variability.fixed, 0.0),
        ("fail_mode", Int32, Fmi3Causality.parameter, Fmi3Variability.tunable, 0),
        ("y", Float64, Fmi3Causality.output, None, 0.0),
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, kind, causality, variability, start in self.VARIABLES:
            setattr(self, name, start)
            extra = {} if variability is None else {"variability": variability}
            if causality not in (Fmi3Causality.output, Fmi3Causality.independent):
                extra["start"] = start
            self.register_variable(kind(name, causality=causality, **extra))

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
        # every live state holds a reference to STATE_TAG: its count counts them
        return {"time": self.time, "y": self.y, "u": self.u, "k": self.k, "tag": STATE_TAG}

    def _set_fmu_state(self, state):
        self.time, self.y, self.u, self.k = state["time"], state["y"], state["u"], state["k"]
