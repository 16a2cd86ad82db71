"""The CTAT system as SSP 1.0: write (.ssd, .ssv), validate, pack and unpack (.ssp).

``write_ssp_directory(fmu_dir, out_dir, ...)`` writes the system from the built FMUs,
``validate_ssd``/``validate_ssv`` check files against the SSP 1.0 schemas and for meaning,
``pack_ssp``/``extract_ssp`` make and safely open the archive.
"""

from .archive import MAX_BYTES, MAX_FILES, SSPArchiveError, extract_ssp, pack_ssp
from .validate import SSPValidationError, validate_ssd, validate_ssv
from .write import (
    CONNECTIONS,
    DEFAULT_MODELS,
    INSTANCES,
    PARAMETER_SETS,
    VARIANTS,
    SSPWriteError,
    SSPWriteWarning,
    Variant,
    write_ssp_directory,
)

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
    "Variant",
    "extract_ssp",
    "pack_ssp",
    "validate_ssd",
    "validate_ssv",
    "write_ssp_directory",
]
