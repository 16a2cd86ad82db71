"""The import graph of ``ftv`` holds its layers (issue 13, issue 32): no import from a lower
layer to a higher one, no import cycle between modules, and, drawn at the level of
packages (a folder below ``ftv/``, or a module directly in it, is one package): no cycle
between packages and no import of another package's ``_private`` names.

Computed statically from every import statement (module level and inside functions), so a
lazy import that breaks a layer fails here too. The layers, low to high, are the README's
"Layout" table (checked here too).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import ftv

PKG = Path(ftv.__file__).resolve().parent
README = PKG.parent / "README.md"

#: layer of each package of ftv (a folder or a module below ftv/), low to high. A package
#: imports only packages of its own layer or below, and never one that imports it back.
LAYERS = {
    "core": 0,  # what an FMU carries: physics, vehicle data, FMU-side contract
    # host utilities, one small job each, any host package may use them (never the core)
    "messages": 1, "outputs": 1, "progress": 1, "runctl": 1, "units": 1,
    "inputs": 1,  # reading a user's text input files (FIFOs, devices, bad UTF-8 refused)
    "interrupts": 1,  # where a signal may be raised (never inside an FMU or a callback)
    "resources": 1,  # where the package's files and a checkout are
    "client": 1,  # ftv trim --server: the resident worker's client (standard library only)
    "ssp": 2, "fmi": 2,  # SSP writer/reader, FMU build
    "master": 3,  # the fmpy co-simulation master
    "trim": 4,  # trim, linearisation, plants, the Cm0 calibration
    "autopilot": 5,  # the autopilot's design and its closed-loop variants
    "builder": 6,  # ftv build, build-component, check-component; the default system
    "conformance": 6,  # deprecated alias of ftv.builder.conformance
    "mission": 7,  # closed-loop missions
    "study": 8,  # studies, mission sweeps, the swap study, uncertainty bands
    "inference": 9,  # calibration from measurements: writes and runs study specs
    "paper": 10,  # the report
    "api": 11, "_apidoc": 11,  # the public Python API and its reference page
    "cli": 12, "launch": 13,
    "serve": 13,  # ftv serve: runs requests through the command line's ftv trim
}  # fmt: skip


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            own = (node.module or "").split(".") if node.module else []
            base = own if node.level == 0 else pkg[: len(pkg) - (node.level - 1)] + own
            mod = ".".join(p for p in base if p)
            subs = [f"{mod}.{a.name}" for a in node.names]
            # ``from pkg import module`` depends on the module; the package only when a
            # name is not a module of it
            targets = subs if all(s in known for s in subs) else [mod, *subs]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t.startswith("ftv.") and t != name:
                found.add(t)
    return found


def _graph() -> dict[str, set[str]]:
    known = _modules()
    return {m: _imports(m, p, known) for m, p in known.items()}


def _layer(mod: str) -> int | None:
    parts = mod.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def test_every_part_of_ftv_has_a_layer():
    missing = sorted({m.split(".")[1] for m in _graph() if m != "ftv" and _layer(m) is None})
    assert not missing, f"add these to LAYERS (and the README layout table): {missing}"


def test_no_import_from_a_lower_layer_to_a_higher_one():
    bad = [
        f"{m} (layer {_layer(m)}) imports {t} (layer {_layer(t)})"
        for m, targets in _graph().items()
        for t in targets
        if _layer(m) is not None and _layer(t) is not None and _layer(t) > _layer(m)
    ]
    assert not bad, "\n".join(sorted(bad))


def test_the_core_imports_nothing_outside_the_core():
    bad = [
        f"{m} imports {t}"
        for m, targets in _graph().items()
        if m.startswith("ftv.core")
        for t in targets
        if not t.startswith("ftv.core")
    ]
    assert not bad, "\n".join(sorted(bad))


def test_no_import_cycles():
    """Strongly connected components of the module import graph (the master's Tarjan
    search, ftv.master.graph, over module indices): none may hold more than one module."""
    from ftv.master.graph import strongly_connected

    g = _graph()
    names = sorted(g)
    index = {m: i for i, m in enumerate(names)}
    succ = [{index[t] for t in g[m] if t in index} for m in names]
    cycles = [[names[i] for i in c] for c in strongly_connected(succ) if len(c) > 1]
    assert not cycles, "\n".join(" <-> ".join(c) for c in cycles)


def _package(mod: str) -> str | None:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else None


def _package_graph() -> dict[str, dict[str, list[str]]]:
    """package -> {package it imports: the module imports that make the arrow}."""
    out: dict[str, dict[str, list[str]]] = {}
    for m, targets in _graph().items():
        a = _package(m)
        for t in targets:
            b = _package(t)
            if a is not None and b is not None and a != b:
                out.setdefault(a, {}).setdefault(b, []).append(f"{m} -> {t}")
    return out


def test_no_package_imports_a_higher_layer():
    bad = [
        f"{a} (layer {LAYERS[a]}) imports {b} (layer {LAYERS[b]}): {', '.join(sorted(why))}"
        for a, arrows in _package_graph().items()
        for b, why in arrows.items()
        if a in LAYERS and b in LAYERS and LAYERS[b] > LAYERS[a]
    ]
    assert not bad, "\n".join(sorted(bad))


def test_no_package_level_cycles():
    """Strongly connected components of the package graph: no two packages import each
    other, directly or round a loop (each file-level chain may be acyclic and the packages
    still tangled: ``study`` -> ``uncertainty`` -> ``study`` was one)."""
    from ftv.master.graph import strongly_connected

    g = _package_graph()
    names = sorted(set(g) | {b for arrows in g.values() for b in arrows})
    index = {p: i for i, p in enumerate(names)}
    succ = [{index[b] for b in g.get(p, {})} for p in names]
    cycles = [sorted(names[i] for i in c) for c in strongly_connected(succ) if len(c) > 1]
    detail = [
        f"{' <-> '.join(c)}: " + "; ".join(w for a in c for b in c for w in g.get(a, {}).get(b, []))
        for c in cycles
    ]
    assert not cycles, "\n".join(detail)


def _private_imports(known: dict[str, Path]) -> list[str]:
    """``from ftv.X.y import _name`` (or ``import ftv.X._y``) written outside package X, in
    the modules ``known`` (name -> file)."""
    found = []
    for name, path in known.items():
        pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                own = (node.module or "").split(".") if node.module else []
                base = own if node.level == 0 else pkg[: len(pkg) - (node.level - 1)] + own
                mod = ".".join(p for p in base if p)
                names = [(f"{mod}.{a.name}", a.name) for a in node.names]
            elif isinstance(node, ast.Import):
                names = [(a.name, a.name.rpartition(".")[2]) for a in node.names]
            else:
                continue
            for full, last in names:
                if not full.startswith("ftv.") or _package(full) == _package(name):
                    continue
                inner = full.split(".")[2:-1] + [last]
                if any(p.startswith("_") and not p.startswith("__") for p in inner):
                    found.append(f"{path.name}:{node.lineno}: {name} imports {full}")
    return found


def test_no_import_of_another_packages_private_names():
    bad = _private_imports(_modules())
    assert not bad, "make these public where they are a contract:\n" + "\n".join(sorted(bad))


def _layout_rows() -> list[set[str]]:
    """The packages named in each ``ftv/`` row of the README's Layout table, in order."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Layout") :]
    section = section[: section.index("\n## ", 1)]
    rows = []
    for line in section.splitlines():
        cell = line.split("|")[1] if line.startswith("| `ftv/") else ""
        names = set(re.findall(r"`(?:ftv/)?(\w+)(?:/|\.py)`", cell))
        if names:
            rows.append(names - {"data"})
    return [r for r in rows if r]


def test_the_readme_layout_table_is_the_tree_in_layers():
    """Every package of ftv/ has a row of the README table (and every name there is a
    package), and the rows go up the layers: each row's highest layer is at most the next
    row's lowest."""
    rows = _layout_rows()
    named = set().union(*rows)
    tree = {_package(m) for m in _graph() if m != "ftv"}
    assert named == tree, (sorted(tree - named), sorted(named - tree))
    spans = [(min(LAYERS[p] for p in r), max(LAYERS[p] for p in r), sorted(r)) for r in rows]
    for (lo, hi, r), (lo2, _, r2) in zip(spans, spans[1:], strict=False):
        assert hi <= lo2, f"README row {r} (layers {lo}-{hi}) is above the next row {r2}"


def test_the_package_checks_see_known_arrows(tmp_path):
    """Not empty by a parsing slip: the master imports the SSP reader and the trim the
    master; a private name of another package is found when one is written (the mission
    sweep's old reach into the mission spec), one of its own package is not."""
    g = _package_graph()
    assert "ssp" in g["master"] and "master" in g["trim"]
    (tmp_path / "sweep.py").write_text(
        "from ..mission.spec import _FIELDS, Mission\nfrom .errors import _suggest\n"
        "import ftv.mission._hidden\n"
    )
    found = _private_imports({"ftv.study.sweep": tmp_path / "sweep.py"})
    assert found == [
        "sweep.py:1: ftv.study.sweep imports ftv.mission.spec._FIELDS",
        "sweep.py:3: ftv.study.sweep imports ftv.mission._hidden",
    ]


#: files of ftv/ and components/ over 800 lines, each with the reason it stays whole
LONG_FILES = {
    "ftv/core/aero/datcom.py": "one estimate of one geometry: each function a DATCOM section "
    "(lift slope, centre, body, drag, damping) feeding the next; core code every FMU "
    "carries, so a split is a change of its own with the FMUs rebuilt",
    "ftv/core/propulsion/cycle.py": "one 0-D turbojet cycle whose stations (0 to e) and "
    "running line are solved together; core code every FMU carries",
}


def test_no_file_over_800_lines_without_a_reason():
    """Issue 32: files of at most about 800 lines; the longer ones are listed with their
    reason, and a listed file that got shorter leaves the list."""
    root = PKG.parent
    long = {
        str(p.relative_to(root)): n
        for d in ("ftv", "components")
        for p in (root / d).rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 800
    }
    assert set(long) <= set(LONG_FILES), {f: n for f, n in long.items() if f not in LONG_FILES}
    assert set(LONG_FILES) <= set(long), f"no longer over 800 lines: {set(LONG_FILES) - set(long)}"


def test_the_checks_see_a_known_edge():
    """The graph is not empty by a parsing slip: the airframe imports the rigid body."""
    assert "ftv.core.models.rigid_body" in _graph()["ftv.core.models.airframe"]
