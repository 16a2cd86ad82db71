"""Test component for the master's robustness: an FMU that misbehaves on request.

A first-order lag ``y' = u - y`` with a feed-through output ``e = gain u + y``. From the
time ``t_fail`` on, ``mode`` makes it misbehave:

=====  ==================================================================================
mode   from t >= t_fail
=====  ==================================================================================
0      nothing (a well-behaved component)
1      fmi2DoStep raises (the FMU returns fmi2Error with the message)
2      fmi2DoStep returns fmi2Discard (``do_step`` returns False, no error logged)
3      fmi2DoStep hangs in Python code (a busy loop)
4      fmi2DoStep hangs in native code (``time.sleep``: no Python bytecode runs)
5      the output ``y`` is NaN (the step itself returns fmi2OK)
6      fmi2DoStep hangs and swallows every exception (a loop that catches BaseException)
=====  ==================================================================================
"""

import math
import time

from ftv.core.fmi.slave import Experiment, FtvSlave, Var


class Faulty(FtvSlave):
    model_name = "FtvFaulty"
    description = "A first-order lag that misbehaves on request (ftv robustness tests)"
    author = "ftv"
    default_experiment = Experiment(start=0.0, stop=1.0, step=0.01)

    variables = (
        Var("u", "input", start=0.0, unit="1", description="lag input"),
        Var("mode", "parameter", type=int, start=0, range=(0, 6),
            description="0: none; from t_fail on 1: error, 2: discard, 3: hang (Python), "
            "4: hang (native sleep), 5: NaN output, 6: hang swallowing exceptions"),
        Var("t_fail", "parameter", start=0.05, unit="s", description="time the fault starts"),
        Var("gain", "parameter", start=0.5, unit="1", description="feed-through gain of e"),
        Var("y0", "parameter", start=1.0, unit="1", description="initial output"),
        Var("y", "output", unit="1", depends_on=(), initial_depends_on=("y0",),
            description="lag output (the state)"),
        Var("e", "output", unit="1", depends_on=("u",), initial_depends_on=("y0", "gain"),
            description="gain u + y (direct feed-through of u)"),
    )  # fmt: skip

    def initialize(self, t0: float) -> None:
        self.x = self.y0

    def outputs(self, t: float) -> None:
        self.y = math.nan if (self.mode == 5 and t >= self.t_fail) else self.x
        self.e = self.gain * self.u + self.x

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.mode == 2 and current_time >= self.t_fail:
            return False  # fmi2Discard, nothing logged
        return super().do_step(current_time, step_size)

    def step(self, t: float, dt: float) -> None:
        if t >= self.t_fail:
            if self.mode == 1:
                raise RuntimeError(f"mode 1: the step from t={t!r} s fails on purpose")
            if self.mode == 3:
                while True:
                    pass
            if self.mode == 4:
                time.sleep(3600.0)
            if self.mode == 6:
                while True:
                    try:
                        while True:
                            pass
                    except BaseException:  # noqa: BLE001, S110 - the fault under test
                        pass
        self.x += (self.u - self.x) * (1.0 - math.exp(-dt))
