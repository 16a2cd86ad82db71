"""The CTAT system as SSP 1.0: write (.ssd, .ssv), validate, pack and unpack (.ssp).

``SYSTEM`` (:mod:`ftv.ssp.system`) is the composition read from ``ftv/data/ctat/system.toml``;
``write_ssp_directory(fmu_dir, out_dir, ...)`` writes the system from the built FMUs,
``validate_ssd``/``validate_ssv`` check files against the SSP 1.0 schemas and for meaning,
``pack_ssp``/``extract_ssp`` make and safely open the archive, ``pack_variant`` the archive
of one variant alone.
"""

import importlib

#: public name -> submodule that defines it; imported on first use (PEP 562), so that reading
#: the catalog (ftv.ssp.system, e.g. for a command's --help) does not import lxml and numpy
_WHERE = {
    **dict.fromkeys(
        ("MAX_BYTES", "MAX_FILES", "SSPArchiveError", "extract_ssp", "pack_ssp", "pack_variant"),
        "archive",
    ),
    **dict.fromkeys(
        (
            "CONNECTIONS",
            "DEFAULT_MODELS",
            "INSTANCES",
            "PARAMETER_SETS",
            "SYSTEM",
            "VARIANTS",
            "SystemCatalog",
            "SystemCatalogError",
            "Variant",
            "load_system",
        ),
        "system",
    ),
    **dict.fromkeys(("SSPValidationError", "validate_ssd", "validate_ssv"), "validate"),
    **dict.fromkeys(("SSPWriteError", "SSPWriteWarning", "write_ssp_directory"), "write"),
}


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)


__all__ = [
    "CONNECTIONS",
    "DEFAULT_MODELS",
    "INSTANCES",
    "MAX_BYTES",
    "MAX_FILES",
    "PARAMETER_SETS",
    "VARIANTS",
    "SSPArchiveError",
    "SSPValidationError",
    "SSPWriteError",
    "SSPWriteWarning",
    "SYSTEM",
    "SystemCatalog",
    "SystemCatalogError",
    "Variant",
    "extract_ssp",
    "load_system",
    "pack_ssp",
    "pack_variant",
    "validate_ssd",
    "validate_ssv",
    "write_ssp_directory",
]
