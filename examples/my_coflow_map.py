"""A user's own co-flow map component, built from a CSV table (from a test rig or CFD).

    ftv build-component examples/my_coflow_map.py:MyCoflowMap --slot coflow_map --out my_map.fmu
    ftv check-component my_map.fmu --slot coflow_map
    ftv trim cruise --swap coflow_map=my_map.fmu

The table (``my_coflow_table.csv`` beside this file: ``ms_ratio [%], deflection [deg],
thrust_ratio [1]``) is read and checked when the class is built (units in the header,
ms_ratio strictly increasing from 0, deflection 0 in a leading dead zone and strictly
increasing after it, thrust ratio in (0, 1]); a bad table stops the build with the line and
column at fault. ``bundled_text`` makes the build embed the table in the FMU, so the FMU
works wherever it is copied. The slot's connectors, units and ranges come from the base
class ``ftv.core.slots.CoflowMapSlot`` (docs/SLOTS.md).
"""

from ftv.core.propulsion.coflow import TabulatedCoflowMap
from ftv.core.slots import CoflowMapSlot, bundled_text

TABLE_FILE = "my_coflow_table.csv"
TABLE = bundled_text(__file__, TABLE_FILE)  # read now; embedded in the FMU by the build


class MyCoflowMap(CoflowMapSlot):
    description = (
        "Co-flow FTV map of our nozzle from my_coflow_table.csv (rig data): dead zone below "
        "2 % of the primary flow, monotone PCHIP interpolation"
    )

    def make_map(self):
        return TabulatedCoflowMap.from_text(TABLE, TABLE_FILE)
