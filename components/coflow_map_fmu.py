"""CoflowMap FMUs (swappable): signed secondary/primary mass-flow ratio per slot ->
thrust-vector angles (seed Fig. 11). Two variants with identical connectors:
``CoflowMapQuadratic`` (the seed's second-order trend with dead zone) and
``CoflowMapTabulated`` (a CSV table of r, deflection, thrust ratio)."""

import re

from ftv.core.fmi.files import FileParameterError, read_file_parameter
from ftv.core.propulsion.coflow import CoflowTableError, QuadraticCoflowMap, TabulatedCoflowMap
from ftv.core.slots import CoflowMapSlot, Var
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
#: the shipped table, read when the module loads (a host may delete the unpacked FMU later)
_SHIPPED_TABLE = TabulatedCoflowMap.from_vehicle(_V)
#: the slot's connectors, as its contract declares them (ftv.core.slots; the base class
#: computes them: pitch and yaw slots act independently, thrust ratios multiply)
_CONNECTORS = CoflowMapSlot.variables


def _p(name, unit, key):
    p = _V[key]
    return Var(
        name,
        "parameter",
        start=p.si()[0],
        unit=unit,
        description=f"{p.description} ({p.source.split(':')[0]})",
    )


class CoflowMapQuadratic(CoflowMapSlot):
    model_name = "CoflowMapQuadratic"
    init_inputs = ()  # initialize reads parameters only
    stateless = True  # the deflection and thrust ratios of the current inputs
    description = (
        "Co-flow FTV map, quadratic with dead zone (AIAA 2006-4980 Fig. 11): delta = a0 + a1 r "
        "+ a2 r^2 for r >= r_dead, through the case study (13.86 %, 13.81 deg)"
    )
    variables = (
        *_CONNECTORS,
        _p("r_dead_set", "1", "coflow.r_dead"),
        _p("r_case", "1", "coflow.r_case"),
        _p("delta_case", "rad", "coflow.delta_case"),
        _p("a2", "rad", "coflow.a2"),
        _p("delta_max_set", "rad", "coflow.delta_max"),
    )

    def make_map(self):
        return QuadraticCoflowMap(
            r_dead=self.r_dead_set, r_case=self.r_case, delta_case=self.delta_case,
            a2=self.a2, delta_max=self.delta_max_set,
        )  # fmt: skip


class CoflowMapTabulated(CoflowMapSlot):
    model_name = "CoflowMapTabulated"
    init_inputs = ()  # initialize reads parameters only
    stateless = True  # the deflection and thrust ratios of the current inputs
    description = (
        "Co-flow FTV map from a table (CSV: ms_ratio [%], deflection [deg], thrust_ratio [1]), "
        "monotone PCHIP interpolation; the shipped table samples the quadratic map"
    )
    variables = (
        *_CONNECTORS,
        Var(
            "table_file",
            "parameter",
            type=str,
            start="",
            description="CSV table of the map; empty: the CTAT table shipped in the FMU",
        ),
    )

    def make_map(self):
        if self.table_file:
            # only inside the FMU's resources or the SSP, a bounded regular file; a table
            # that does not parse is reported by line, never by quoting its contents
            path, data = read_file_parameter("table_file", self.table_file, self.resources)
            try:
                return TabulatedCoflowMap.from_text(data.decode("utf-8"), str(path))
            except (CoflowTableError, UnicodeDecodeError) as exc:
                line = re.search(r"\bline (\d+)", str(exc))
                where = f", line {line.group(1)}" if line else ""
                raise FileParameterError(
                    f"parameter table_file = {self.table_file!r}: {path}{where} is not a "
                    "co-flow table (CSV, header 'ms_ratio [%],deflection [deg],thrust_ratio "
                    "[1]', then numbers; see ftv.core.propulsion.coflow)"
                ) from None
        return _SHIPPED_TABLE
