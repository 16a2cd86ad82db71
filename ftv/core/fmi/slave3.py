"""What a component imports in an FMI 3.0 FMU: ``from ftv.core.fmi.slave import FtvSlave``.

The FMI 3.0 build (``ftv.fmi.build``, ``standard="3.0"``) puts this file's text in the
vendored core as ``core/fmi/slave.py``: a component script (and ``ftv.core.slots``, whose
slots derive from ``FtvSlave``) keeps its ``from ftv.core.fmi.slave import ...`` and gets
the FMI 3.0 adapter (:mod:`.fmi3slave`); the names are those of :mod:`.slave` otherwise.
Importable as it is, for tests and for a component written for FMI 3.0 only.
"""

from __future__ import annotations

from .checks import bound_tolerance
from .contract import Component
from .errors import FmuDeclarationError, FmuInputError
from .fmi3slave import FtvSlave
from .state import FmuState
from .variables import Experiment, Var

__all__ = [
    "Component",
    "Experiment",
    "FmuDeclarationError",
    "FmuInputError",
    "FmuState",
    "FtvSlave",
    "Var",
    "bound_tolerance",
]
