"""The entry module of every FMU binds one class (issue 30).

pythonfmu 0.7.0's binary (``findClass``, PySlaveInstance.cpp) executes the entry module at
each instantiation, then, for every class bound in its namespace, compiles a ``std::regex``
and searches the repr of each class of that class's MRO for ``Fmi2Slave``: a second class
bound there (the bootstrap's base class, as ``from boot import FtvComponent``) doubled that
work, ~5 M instructions per system load (callgrind, ``ftv trim cruise``: 1261.1 M -> 1256.3 M
with one class). Checked on the entry modules the built FMUs ship, FMI 2.0 and 3.0: the
names their top level binds (imports, classes, assignments) hold one class, the FMU's,
whose bases pythonfmu3's class-line pattern still finds (FMI 3.0: ``Fmi3Slave`` named).
"""

from __future__ import annotations

import ast
import re
import zipfile

import pytest

#: pythonfmu3's binary finds the entry class by this pattern on the module's lines (its
#: libpythonfmu-export.so); an edition 3.0 entry module must keep matching it
_PYTHONFMU3_CLASS_LINE = re.compile(r"^class (\w+)\(([^)]*\bFmi3Slave(?:Base)?\b[^)]*)", re.M)


def _entries(fmu_dir):
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as z:
            (name,) = [n for n in z.namelist() if re.fullmatch(r"resources/_ftvslave_\w+\.py", n)]
            yield fmu, z.read(name).decode("utf-8")


def _bound(tree: ast.Module) -> dict[str, ast.AST]:
    """Top-level name -> the statement that binds it."""
    out: dict[str, ast.AST] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef | ast.FunctionDef):
            out[node.name] = node
        elif isinstance(node, ast.Import | ast.ImportFrom):
            for a in node.names:
                out[a.asname or a.name.split(".")[0]] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                out.update({n.id: node for n in ast.walk(t) if isinstance(n, ast.Name)})
    return out


@pytest.mark.parametrize("standard", ["2.0", "3.0"])
def test_entry_module_binds_one_class(built_fmus, standard):
    fmu_dir = built_fmus if standard == "2.0" else built_fmus / "fmi3"
    seen = 0
    for fmu, text in _entries(fmu_dir):
        bound = _bound(ast.parse(text))
        classes = [n for n, node in bound.items() if isinstance(node, ast.ClassDef)]
        assert classes == [fmu.stem], (fmu.name, classes)
        # a name imported from a module (not the module itself) may be a class: only
        # pythonfmu3's Fmi3Slave, which its binary's class line names, is allowed
        from_imports = [n for n, node in bound.items() if isinstance(node, ast.ImportFrom)]
        allowed = [] if standard == "2.0" else ["Fmi3Slave"]
        assert from_imports == allowed, (fmu.name, from_imports)
        if standard == "3.0":
            m = _PYTHONFMU3_CLASS_LINE.search(text)
            assert m is not None and m.group(1) == fmu.stem, fmu.name
        seen += 1
    assert seen >= 8, f"{seen} FMUs in {fmu_dir}"
