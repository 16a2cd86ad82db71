"""The FMI 3.0 lag of the master's tests (``lag3_slave.py``), built with pythonfmu3.

pythonfmu3 0.3.4 writes no ``dependencies`` on ModelStructure's Output and
InitialUnknown: an output without them depends on every input (FMI 3.0 sec. 2.4.8), so
the lag's output, a state, would look like a feed-through and make the stiff system's
feedback an algebraic loop. :func:`build_lag3` declares them as the FMI 2.0 lag does
(``dependencies=""``: the output depends on no input) in the FMU it built.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_lag3(dest: Path) -> Path:
    """FtvLag3.fmu (FMI 3.0) in ``dest``: state get/set and serialization declared."""
    from pythonfmu3 import FmuBuilder

    dest.mkdir(parents=True, exist_ok=True)
    built = Path(FmuBuilder.build_FMU(HERE / "lag3_slave.py", dest=dest / "build",
                                      canGetAndSetFMUState=True, canSerializeFMUState=True,
                                      needsExecutionTool=False))  # fmt: skip
    out = dest / built.name
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode("utf-8")
                text, n = re.subn(r'<(Output|InitialUnknown) (valueReference="\d+")/>',
                                  r'<\1 \2 dependencies=""/>', text)  # fmt: skip
                assert n == 2, "pythonfmu3 wrote another ModelStructure than expected"
                data = text.encode("utf-8")
            zout.writestr(info, data)
    return out
