"""Controls FMU: the system's control inputs (throttle and secondary-flow commands per
engine, yaw command), constant or from a piecewise-constant time table.

The commands' start values are the default system's trimmed cruise
(ftv/data/ctat/trimmed_start.json, ftv.core.start_point): with nothing set, the system
flies the cruise the packed SSP's parameter sets start it at."""

from ftv.core.fmi.slave import Experiment, FtvSlave, Var
from ftv.core.start_point import start_value

_OUT = ("throttle_L", "throttle_R", "ms_pitch_L", "ms_pitch_R", "ms_yaw")
_DESC = {
    "throttle_L": "left engine throttle (0 idle .. 1 max RPM)",
    "throttle_R": "right engine throttle (0 idle .. 1 max RPM)",
    "ms_pitch_L": "left pitch-slot secondary/primary mass-flow ratio, signed",
    "ms_pitch_R": "right pitch-slot secondary/primary mass-flow ratio, signed",
    "ms_yaw": "yaw-slot secondary/primary mass-flow ratio (both engines), signed",
}


#: the range of each command: a throttle 0 .. 1, a signed secondary/primary ratio -1 .. 1
_RANGE = {n: (0.0, 1.0) if n.startswith("throttle") else (-1.0, 1.0) for n in _OUT}


def parse_schedule(text: str) -> list[tuple[float, list[float]]]:
    """'t thr_L thr_R ms_pL ms_pR ms_yaw; ...' -> sorted rows; empty text -> []."""
    rows = []
    for k, chunk in enumerate(c for c in text.split(";") if c.strip()):
        vals = chunk.split()
        if len(vals) != 6:
            raise ValueError(
                f"schedule row {k + 1} {chunk.strip()!r} needs 6 numbers: "
                "time throttle_L throttle_R ms_pitch_L ms_pitch_R ms_yaw"
            )
        nums = [float(v) for v in vals]
        for name, x in zip(_OUT, nums[1:], strict=True):
            lo, hi = _RANGE[name]
            if not lo <= x <= hi:  # (also NaN) the outputs' declared range holds
                raise ValueError(
                    f"schedule row {k + 1} {chunk.strip()!r}: {name} = {x!r} is outside "
                    f"[{lo:g}, {hi:g}]"
                )
        rows.append((nums[0], nums[1:]))
    times = [r[0] for r in rows]
    if times != sorted(times):
        raise ValueError(f"schedule times {times} are not increasing")
    return rows


_CMD_DESC = {
    "throttle_L": "left throttle", "throttle_R": "right throttle",
    "ms_pitch_L": "left pitch secondary-flow ratio",
    "ms_pitch_R": "right pitch secondary-flow ratio", "ms_yaw": "yaw secondary-flow ratio",
}  # fmt: skip


def _trim(name: str) -> float:
    """The trimmed cruise's command ``name`` (dimensionless)."""
    return start_value("controls", name, "1")


class Controls(FtvSlave):
    model_name = "Controls"
    description = (
        "CTAT control inputs: throttle and co-flow secondary-flow commands, constant "
        "(the *_cmd parameters) or from a piecewise-constant time table (schedule); start "
        f"values: the default system's trimmed cruise (throttle {_trim('throttle_L_cmd'):.6f}, "
        f"pitch-slot ratio {_trim('ms_pitch_L_cmd'):.6f}: ftv/data/ctat/trimmed_start.json)"
    )
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)

    variables = (
        *(Var(f"{n}_cmd", "parameter", "tunable", start=_trim(f"{n}_cmd"), unit="1",
              range=_RANGE[n],
              description=f"constant {_CMD_DESC[n]} command")
          for n in _OUT),
        Var("schedule", "parameter", "tunable", type=str, start="",
            description="optional time table 't thr_L thr_R ms_pL ms_pR ms_yaw; ...' "
                        "(values hold from each time on; before the first, the *_cmd values)"),
        # each output is its *_cmd parameter or a schedule value, both checked for its range
        *(Var(n, "output", unit="1", depends_on=(), range=_RANGE[n], description=_DESC[n])
          for n in _OUT),
    )  # fmt: skip

    def initialize(self, t0: float) -> None:
        self.rows = parse_schedule(self.schedule)
        self.t = t0

    def parameters_changed(self) -> None:
        self.rows = parse_schedule(self.schedule)

    def outputs(self, t: float) -> None:
        vals = [getattr(self, f"{n}_cmd") for n in _OUT]
        for t_row, row in self.rows:
            if t >= t_row - 1e-12:
                vals = row
        for n, v in zip(_OUT, vals, strict=True):
            setattr(self, n, v)

    def step(self, t: float, dt: float) -> None:
        self.t = t + dt
