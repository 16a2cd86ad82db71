"""The ``ftv`` vendor annotations of a modelDescription: what an FMU of ours declares that
FMI 2.0 has no attribute for (``<VendorAnnotations><Tool name="ftv">``, written by
:mod:`ftv.core.fmi.fmi2_description`), noted when :mod:`.fmus` reads the description and
asked by the instance (:class:`~.adapter.FMUComponent`). An FMU without them (any user's)
is taken as FMI 2.0 alone says: it has a state."""

from __future__ import annotations

import weakref

__all__ = ["declares_stateless", "is_stateless", "note_annotations", "note_stateless"]

#: the descriptions read that declare their FMU stateless (fmpy's ModelDescription has
#: slots: no attribute of ours on it)
_STATELESS: weakref.WeakSet = weakref.WeakSet()


def declares_stateless(root) -> bool:
    """The modelDescription (lxml root) declares the FMU stateless: its outputs a function
    of its inputs and parameters only (``<VendorAnnotations><Tool name="ftv"><Stateless/>``).
    Absent: the FMU has a state."""
    return root.find("VendorAnnotations/Tool[@name='ftv']/Stateless") is not None


def note_annotations(md, root) -> None:
    """Note what the description ``md`` (its XML ``root``) declares."""
    if declares_stateless(root):
        _STATELESS.add(md)


def note_stateless(md) -> None:
    """Note that ``md`` declares its FMU stateless (a description taken from the cache of
    validated descriptions, :mod:`.description_cache`, which kept what was noted)."""
    _STATELESS.add(md)


def is_stateless(md) -> bool:
    """``md`` (read by :func:`.fmus.read_fmu_description`) declares its FMU stateless."""
    return md in _STATELESS
