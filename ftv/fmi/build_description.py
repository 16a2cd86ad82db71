"""An FMI 3.0 edition's ``sources/buildDescription.xml``: what the FMU needs at run time,
in the machine-readable place FMI 3.0 offers (FMI 3.0 section 2.5.1, the build
description).

The FMU's binary runs Python code in the host's process: it needs a CPython shared
library and numpy and scipy importable by it, none of which the FMU carries
(``needsExecutionTool="false"`` holds: no tool runs it). The build description says so
with one ``BuildConfiguration`` for the platform the FMU has a binary for, listing each as
an external ``Library`` with its version specifier - the package's own requirements
(:func:`~.runtime_doc.runtime_requirements`, typed once in pyproject.toml). It lists no
``SourceFileSet``: the FMU is not meant to be compiled from its sources/ (pythonfmu3's
C++ wrapper, without the ftv shim). The FMI 2.0 edition says the same in its
VendorAnnotations (:mod:`.runtime_doc`).
"""

from __future__ import annotations

__all__ = ["BUILD_DESCRIPTION", "build_description"]

#: where FMI 3.0 puts the build description in the archive
BUILD_DESCRIPTION = "sources/buildDescription.xml"


def build_description(model: str, platform: str = "x86_64-linux", shim: bool = True) -> bytes:
    """The buildDescription.xml of the FMI 3.0 FMU ``model`` (its binary for ``platform``:
    the ftv shim in front of pythonfmu3's, or with ``shim`` False pythonfmu3's alone)."""
    from lxml import etree

    from .runtime_doc import runtime_requirements

    req = runtime_requirements()
    root = etree.Element("fmiBuildDescription", fmiVersion="3.0")
    config = etree.SubElement(
        root,
        "BuildConfiguration",
        modelIdentifier=model,
        platform=platform,
        description=(
            f"binaries/{platform}/{model}.so (prebuilt: "
            + ("the ftv shim in front of pythonfmu3's binary" if shim else "pythonfmu3's binary")
            + ") runs the FMU's Python code in the host's process; it needs the external "
            "libraries below, which the FMU does not carry"
        ),
    )
    etree.SubElement(
        config,
        "Library",
        name="libpython3",
        version=req["python"],
        external="true",
        description=(
            "the CPython shared library (libpython3.X.so): the host's own in a Python host; a "
            "host without Python gets it loaded from $FTV_FMU_LIBPYTHON, else from the "
            "candidates in resources/ftv_libpython.txt"
        ),
    )
    for name in ("numpy", "scipy"):
        etree.SubElement(
            config,
            "Library",
            name=name,
            version=req[name],
            external="true",
            description=f"the Python package {name}, importable by that interpreter",
        )
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
