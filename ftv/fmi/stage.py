"""Steps 2-3 of an FMU build: stage the vendored packages, the entry and bootstrap
modules, and run pythonfmu's builder over them (pythonfmu3's for an FMI 3.0 edition:
:mod:`.edition`, which also makes the core that edition's).

The physics core (:func:`~.vendor.vendor_files`, with the parsed vehicle data and its
bytecode) becomes ``_ftvcore_<digest>``, named by the digest of its content: the FMUs
of one build carry the same core and share one copy of it in a process. The slave
script goes into a package of its own, ``_ftvcomp_<Model>_<digest>``, with its ftv
imports rewritten to the core's name; the entry module ``_ftvslave_<Model>_<digest>.py``
and its bootstrap ``_ftvboot_<Model>_<digest>.py`` are unique too (pythonfmu issue #228:
two FMUs whose slave modules share a name cannot load in one process).
"""

from __future__ import annotations

import contextlib
import io
import shutil
import sysconfig
from pathlib import Path

from .. import __version__ as FTV_VERSION
from .bytecode import compile_bytecode
from .component import isolated_imports
from .digests import code_manifest, core_digest, packages_digest, source_digest
from .edition import EDITIONS, Edition
from .errors import FmuBuildError
from .templates import BOOTSTRAP, ENTRY
from .vendor import FTV_DIR, rewrite_ftv_imports, vendor_files

__all__ = ["CORE_TOP", "pythonfmu_build", "write_entry"]

#: the top of the file names the core's bytecode records (compiled before the core is named)
CORE_TOP = "_ftvcore"


def write_entry(
    script: Path,
    cls_name: str,
    model: str,
    core: Path,
    comp: Path,
    entry: Path,
    boot: Path,
    label: str,
    core_pyc: list[Path],
    ed: Edition = EDITIONS["2.0"],
) -> dict[str, bytes]:
    """The component package (the script, its ftv imports pointed at the vendored core),
    the bytecode of both packages (the core's, ``core_pyc``, compiled before the core was
    named: :func:`pythonfmu_build`), the bootstrap module (checks, stages, imports) and the
    entry module pythonfmu loads; returns the bytecode files by their name in the FMU
    (pythonfmu's builder leaves every ``__pycache__`` out: postprocess adds them, and the
    bootstrap's once its pythonfmu digests are filled in)."""
    pkg = core.name
    component = rewrite_ftv_imports(script.read_text(encoding="utf-8"), pkg, label=label)
    stem = script.stem if script.stem.isidentifier() and script.stem != "__init__" else "_component"
    comp.mkdir()
    (comp / "__init__.py").write_text(
        f'"""The component script of the FMU {model} (its core: {pkg})."""\n', encoding="utf-8"
    )
    (comp / f"{stem}.py").write_text(component, encoding="utf-8")
    bytecode = {
        f"resources/{d.name}/{p.relative_to(d).as_posix()}": p.read_bytes()
        for d, pycs in ((core, core_pyc), (comp, compile_bytecode(comp)))
        for p in pycs
    }
    packages = {d.name: code_manifest(d) for d in (core, comp)}
    fields = dict(
        model=model,
        pkg=pkg,
        comp=comp.name,
        component=stem,
        cls=cls_name,
        packages=packages,
        code_sha256=packages_digest(packages),
        package_sha256={k: packages_digest({k: m}) for k, m in packages.items()},
        ftv_version=FTV_VERSION,
        entry=entry.stem,
        boot=boot.stem,
    )
    entry_template, boot_template = ed.templates(ENTRY, BOOTSTRAP)
    boot.write_text(boot_template.format(**fields), encoding="utf-8")
    entry.write_text(entry_template.format(**fields), encoding="utf-8")
    return bytecode


def _write_libpython_list(path: Path) -> None:
    """Where the shim finds libpython when the host has none (first one that loads wins)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    candidates = []
    for n in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if n and ".so" in n:
            candidates += [str(Path(libdir) / n), n]
    path.write_text(
        "# libpython candidates for non-Python hosts (ftv shim); first that loads wins\n"
        + "".join(f"{c}\n" for c in dict.fromkeys(candidates)),
        encoding="utf-8",
    )


def pythonfmu_build(
    script: Path,
    cls_name: str,
    model: str,
    extras: list[Path],
    tmp: Path,
    label: str,
    ed: Edition = EDITIONS["2.0"],
) -> tuple[Path, dict[str, bytes]]:
    """Stage the vendored sources (the core of edition ``ed``), run its pythonfmu's
    builder; return the raw FMU path and the core's bytecode files (by name in the FMU)."""
    builder, options = ed.builder()

    stage = tmp / "stage"
    stage.mkdir()
    core_tmp = stage / "_core"
    for f in vendor_files(script):  # the physics core and the data, nothing host-side
        dest = core_tmp / f.relative_to(FTV_DIR)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, dest)
    ed.core_files(core_tmp)  # this edition's adapter only
    from ..core.vehicle import write_parsed_snapshot

    for d in sorted({p.parent for p in (core_tmp / "data").rglob("*.toml")}):
        write_parsed_snapshot(d)  # the FMU's import reads the parsed data, not the TOML
    # the bytecode before the name (its recorded file names do not hold the name): the
    # name covers every file of the core, so two cores of one name are the same files
    core_pyc = compile_bytecode(core_tmp, CORE_TOP)
    pkg = f"_ftvcore_{core_digest(core_tmp)}"
    core = stage / pkg
    core_tmp.rename(core)
    core_pyc = [core / p.relative_to(core_tmp) for p in core_pyc]
    digest = source_digest(script, cls_name, model, core, extras)
    comp = stage / f"_ftvcomp_{model}_{digest}"
    entry = stage / f"_ftvslave_{model}_{digest}.py"
    boot = stage / f"_ftvboot_{model}_{digest}.py"
    bytecode = write_entry(script, cls_name, model, core, comp, entry, boot, label, core_pyc, ed)
    lp = stage / "ftv_libpython.txt"
    _write_libpython_list(lp)

    project = [core, comp, boot, lp]
    for p in extras:
        if p.name in {pkg, comp.name, entry.name, boot.name, ed.pythonfmu, "slavemodule.txt"}:
            raise FmuBuildError(f"{label}: extra resource {p} clashes with a built-in name")
        project.append(p)

    out = tmp / "raw"
    with isolated_imports():
        log = io.StringIO()
        try:
            with contextlib.redirect_stdout(log):
                raw = builder.build_FMU(entry, dest=out, project_files=project, **options)
        except Exception as exc:
            raise FmuBuildError(
                f"{label}: {ed.pythonfmu}'s builder failed: {type(exc).__name__}: {exc}\n"
                + log.getvalue()
            ) from exc
    return Path(raw), bytecode
