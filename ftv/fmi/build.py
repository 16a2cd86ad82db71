"""Build a self-contained FMI 2.0 or FMI 3.0 co-simulation FMU from an ftv component slave
script (one declaration, two standards: ``standard="2.0"`` or ``"3.0"``; what the FMI 3.0
edition does otherwise - pythonfmu3, the core with the FMI 3.0 adapter, the
instantiationToken - is in :mod:`.edition`).

``build_fmu(slave_script, dest_dir)`` does, in order (each step a module of ``ftv.fmi``):

1. imports the slave script (which uses ``from ftv.core.fmi.slave import FtvSlave, Var`` and
   ``from ftv.<...> import ...``) and finds its one FtvSlave class; the class's variable
   table is checked when the class is defined, and its declared direct feed-through is
   checked by perturbing each input (:func:`~.probe.probe_dependencies`)
   [:mod:`.component`, :mod:`.probe`];
2. vendors, of the ``ftv`` package, the FMU side whole - the physics core ``ftv.core``
   and the vehicle data, once the script's import closure (computed statically:
   :func:`import_closure`) is known to stay inside it (the build refuses a component that
   reaches the host side - master, ssp, trim, study, paper, cli) - into the FMU's
   resources as ``_ftvcore_<digest>``, named by the digest of its content: the FMUs of
   one build carry the same core and share one copy of it in a process. The slave script
   goes into a package of its own, ``_ftvcomp_<Model>_<digest>`` (under its own file
   name, so tracebacks name it; else as ``_component.py``), with its ``ftv`` imports
   rewritten to the core's name; the entry module pythonfmu loads,
   ``_ftvslave_<Model>_<digest>.py``, is a few lines (pythonfmu 0.7.0 compiles and runs it
   again at every instantiation): its bootstrap ``_ftvboot_<Model>_<digest>.py``,
   imported once per process, carries the SHA-256 of every file of both packages
   (checked before any import, see its docstring). The entry module, the bootstrap and
   the component package are unique (pythonfmu issue #228: two FMUs whose slave modules
   share a name cannot load in one process): ``<digest>`` is a hash of everything the
   FMU's code is made of, so two FMUs, or two versions of one FMU, live in one process;
   a changed core is another ``_ftvcore_`` package beside the first [:mod:`.vendor`:
   what is carried; :mod:`.stage`: the staged packages; :mod:`.templates`: the entry and
   bootstrap modules; :mod:`.digests`: the manifests and names; :mod:`.bytecode`];
3. runs pythonfmu's builder (``FmuBuilder.build_FMU``, state get/set and serialization
   on, no external tool), which also copies pythonfmu's own Python files into the
   resources (pythonfmu's binary imports them) [:mod:`.stage`];
4. puts the ftv C shim (``ftv/fmi/shim/ftv_fmi2_shim.c``, compiled here with the
   system C compiler) in front of pythonfmu's Linux binary: errors the Python side logs
   come back as fmi2Error, and a non-Python host gets libpython loaded for it
   [:mod:`.shim`];
5. post-processes modelDescription.xml with lxml: checks that every variable has a
   description, every Real a defined unit, every output an ``initial`` and an entry in
   ModelStructure/Outputs, sets ``generationTool`` and a GUID that is a hash of the
   content (so building twice gives the same modelDescription apart from the date)
   [:mod:`.pack`, :mod:`.verify`];
6. validates the FMU with ``fmpy.validation.validate_fmu`` and only then moves it to
   ``dest_dir/<Model>.fmu``; on any problem, raises :class:`FmuBuildError` naming the
   FMU and the problem, and leaves no file behind [:mod:`.verify`].

This module is the entry point: :func:`build_fmu`, and the build's public names from the
modules of their steps. Build-time needs: pythonfmu, fmpy, lxml, a C compiler (``$CC`` or
cc/gcc) unless ``c_shim=False``. What the FMU needs at run time: see docs/FMU_HOSTS.md.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .bytecode import compile_bytecode
from .component import check_declarations, isolated_imports, load_component_class
from .digests import code_manifest, packages_digest
from .edition import STANDARDS, edition
from .errors import FmuBuildError
from .pack import postprocess
from .shim import compiled_shim
from .stage import pythonfmu_build
from .vendor import FMU_SIDE, FTV_DIR, import_closure, rewrite_ftv_imports
from .verify import validate_fmu_file

#: the public names of the FMU build, importable from here as they always were (each
#: defined in the module of its step)
__all__ = [
    "FMU_SIDE",
    "FTV_DIR",
    "STANDARDS",
    "FmuBuildError",
    "build_fmu",
    "code_manifest",
    "compile_bytecode",
    "import_closure",
    "packages_digest",
    "rewrite_ftv_imports",
]


# ------------------------------------------------------------------ public entry point
def build_fmu(
    slave_script: Path,
    dest_dir: Path,
    extra_resources: Iterable[Path] = (),
    *,
    model_name: str | None = None,
    class_name: str | None = None,
    c_shim: bool = True,
    check_dependencies: bool = True,
    validate: bool = True,
    standard: str = "2.0",
) -> Path:
    """Build ``dest_dir/<Model>.fmu`` from a component slave script; return its path.

    Args:
        slave_script: Python file defining one ``FtvSlave`` subclass (``class_name`` picks
            one if it defines several).
        dest_dir: where the .fmu goes (created if missing); an existing FMU of the same
            name is replaced only when the new one validates.
        extra_resources: files or directories copied into the FMU's resources folder.
        model_name: FMU modelName/modelIdentifier (default: the class's ``model_name``,
            else the class name). Building one script under two names gives two FMUs
            that load side by side in one process.
        c_shim: put the ftv C shim in front of pythonfmu's Linux binary (needs a C
            compiler). Without it, errors come back as fmi2Discard from fmi2DoStep and
            fmi2OK from other calls (the error is still logged), and a non-Python host
            must load libpython itself.
        check_dependencies: verify the declared direct feed-through by perturbing inputs.
        validate: run fmpy's validation (a failure raises FmuBuildError).
        standard: "2.0" (pythonfmu) or "3.0" (pythonfmu3): the FMI standard of the FMU,
            built from the same component class.
    """
    ed = edition(standard)
    slave_script = Path(slave_script).resolve()
    dest_dir = Path(dest_dir)
    extras = [Path(p).resolve() for p in extra_resources]
    label = slave_script.name
    if not slave_script.is_file():
        raise FmuBuildError(f"FMU build: slave script {slave_script} does not exist")
    for p in extras:
        if not p.exists():
            raise FmuBuildError(f"FMU build of {label}: extra resource {p} does not exist")

    with isolated_imports():
        cls = load_component_class(slave_script, class_name)
        name = _model_name(model_name or cls._ftv_model_name, slave_script)
        label = f"FMU {name} (from {slave_script.name})"
        check_declarations(cls, label)
        if check_dependencies:
            from .probe import probe_dependencies

            problems = probe_dependencies(cls)
            if problems:
                raise FmuBuildError(
                    f"{label}: declared dependencies are not truthful:\n  " + "\n  ".join(problems)
                )

    shim_bytes = _shim(ed.standard) if c_shim else None
    dest_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"ftv_fmu_{name}_") as tmp:
        tmp = Path(tmp)
        raw, bytecode = pythonfmu_build(slave_script, cls.__name__, name, extras, tmp, label, ed)
        # a new file beside the target (O_EXCL: a link planted in dest_dir is not written
        # through), renamed over it once it validates
        fd, part = tempfile.mkstemp(prefix=f".{name}.", suffix=".part.fmu", dir=dest_dir)
        os.close(fd)
        final_tmp = Path(part)
        try:
            postprocess(raw, final_tmp, name, shim_bytes, label, bytecode, ed)
            if validate:
                validate_fmu_file(final_tmp, label)
            target = dest_dir / f"{name}.fmu"
            os.chmod(final_tmp, 0o666 & ~_umask())  # mkstemp's file is 0600
            os.replace(final_tmp, target)
        finally:
            final_tmp.unlink(missing_ok=True)
    return target


def _model_name(name: str, script: Path) -> str:
    """``name`` if it can name the FMU's files (a C identifier of at most 64 characters)."""
    if not name.isidentifier() or not name.isascii() or len(name) > 64:
        shown = name if len(name) <= 80 else name[:80] + "..."
        raise FmuBuildError(
            f"FMU build of {script.name}: model name {shown!r} is not a C identifier "
            "of at most 64 characters (it names the FMU's files); give e.g. --model-name MyMap"
        )
    return name


def _shim(standard: str) -> bytes | None:
    """The compiled C shim of ``standard``; None for FMI 3.0 while ``ftv.fmi.shim`` builds
    the FMI 2.0 shim only (the FMU then runs on pythonfmu3's binary alone: errors come
    back as fmi3Error from fmi3DoStep, logged with fmi3Error status from the other calls)."""
    import inspect

    if standard == "2.0":
        return compiled_shim()
    if "standard" not in inspect.signature(compiled_shim).parameters:
        return None
    return compiled_shim(standard=standard)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
