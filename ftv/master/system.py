"""The co-simulation master: an SSP system of FMI 2.0 co-simulation FMUs run with fmpy.

Algorithm (fixed communication step h):

1. At each communication point the connected values are propagated through the
   direct feed-through graph (from the FMUs' ModelStructure dependencies): components
   whose connected outputs depend on no input go first, the rest in topological order,
   so a chain like controls -> coflow_map -> engine -> nozzle -> airframe is consistent at
   one instant (Gauss-Seidel over the graph). A cycle of feed-through is an algebraic
   loop: it is iterated to a relative tolerance and reported if it does not converge.
2. Every FMU then steps from t to t + h with its inputs held (zero-order hold); so the
   coupling error is first order in h.

Connections convert between compatible units (``ftv.units``) and refuse incompatible
ones. Results are recorded at every communication point.
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from ..units import UnitError, canonical, compatible, convert
from .results import ResultWriter
from .ssd import SSDError, SystemStructure, read_ssd, read_ssv


class MasterError(RuntimeError):
    """A co-simulation that cannot be set up or cannot go on (message names the part)."""


class AlgebraicLoopError(MasterError):
    pass


_STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal"}


class FMUStatusError(MasterError):
    """An FMU returned fmi2Discard, fmi2Error or fmi2Fatal."""

    def __init__(self, comp, function: str, status: int):
        self.component, self.function, self.status = comp.name, function, status
        super().__init__(
            f"component {comp.name!r} ({comp.path.name}) returned "
            f"{_STATUS.get(status, status)} from {function}"
        )


_CAUSALITY_KIND = {
    "input": "input",
    "output": "output",
    "parameter": "parameter",
    "calculatedParameter": "calculatedParameter",
}


def _parse_setting(text: str, target_unit: str) -> float:
    """A value from the command line: ``"50"`` (in the variable's unit) or ``"50 kg"``."""
    from ..units import UNITS, parse_quantity

    if re.search(r"[A-Za-z%°]", text.replace("e", "").replace("E", "")):
        si = parse_quantity(text)
        return convert(si, UNITS[canonical(target_unit)][0], target_unit)
    return float(text)


def _unit_of(var) -> str | None:
    if var.unit:
        return var.unit
    if var.declaredType is not None and getattr(var.declaredType, "unit", None):
        return var.declaredType.unit
    return None


@dataclass
class _Link:
    src: int  # index of the source component
    src_slot: int  # index into the source's connected-output buffer
    factor: float
    offset: float


class FMUComponent:
    """One FMU instance in the system, with preallocated ctypes buffers."""

    def __init__(self, name: str, fmu_path: Path, workdir: Path, logger=None):
        if not fmu_path.is_file():
            raise MasterError(
                f"component {name!r}: FMU {fmu_path} not found; run 'python build_fmus.py' "
                "or correct the component's source"
            )
        from ..ssp.archive import extract_ssp

        self.name = name
        self.path = fmu_path
        try:
            self.md = read_model_description(str(fmu_path), validate=False)
        except Exception as exc:  # fmpy raises several kinds
            raise MasterError(f"component {name!r}: cannot read {fmu_path}: {exc}") from None
        if self.md.coSimulation is None:
            raise MasterError(f"component {name!r}: {fmu_path} is not a co-simulation FMU")
        self.unzipdir = workdir / f"fmu_{name}"
        extract_ssp(fmu_path, self.unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.logger = logger
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(self.unzipdir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(loggingOn=False)
        # the raw ctypes entry points for the hot path (fmpy's wrappers add ~10 us a call)
        fn = self.fmu._functions
        self._c = self.fmu.component
        self._raw_get = fn["fmi2GetReal"]
        self._raw_set = fn["fmi2SetReal"]
        self._raw_step = fn["fmi2DoStep"]
        # direct feed-through: output name -> names of inputs it depends on, in step mode
        # (ModelStructure/Outputs) and in initialization mode (InitialUnknowns)
        inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}
        self.depends_by_mode: dict[str, dict[str, set[str]]] = {}
        for mode, unknowns in (("step", self.md.outputs), ("init", self.md.initialUnknowns)):
            deps_map: dict[str, set[str]] = {}
            for unk in unknowns:
                deps = unk.dependencies
                if deps is None:  # not declared: depends on every input (FMI default)
                    deps_map[unk.variable.name] = set(inputs)
                else:
                    deps_map[unk.variable.name] = {d.name for d in deps if d.name in inputs}
            self.depends_by_mode[mode] = deps_map
        for name, deps in self.depends_by_mode["step"].items():  # outputs not listed initially
            self.depends_by_mode["init"].setdefault(name, deps)
        self.depends = self.depends_by_mode["step"]
        self.in_names: list[str] = []
        self.in_links: list[_Link] = []
        self.out_names: list[str] = []

    def finalize_buffers(self) -> None:
        n_in, n_out = len(self.in_names), len(self.out_names)
        self._in_vr = (ctypes.c_uint * n_in)(*[self.vr[n] for n in self.in_names])
        self._in_val = (ctypes.c_double * n_in)()
        self.out_val = [0.0] * n_out
        self._plans = {mode: self._split(deps) for mode, deps in self.depends_by_mode.items()}
        self.use("step")

    def _split(self, deps: dict[str, set[str]]):
        """Connected outputs split into state-only (no input dependency) and feed-through."""
        st = [i for i, n in enumerate(self.out_names) if not deps.get(n)]
        ft = [i for i, n in enumerate(self.out_names) if deps.get(n)]

        def arrays(idx):
            vr = (ctypes.c_uint * len(idx))(*[self.vr[self.out_names[i]] for i in idx])
            return idx, vr, (ctypes.c_double * len(idx))()

        return arrays(st), arrays(ft)

    def use(self, mode: str) -> None:
        """Select the dependencies of 'init' (initialization mode) or 'step' mode."""
        (self._st_idx, self._st_vr, self._st_val), (self._ft_idx, self._ft_vr, self._ft_val) = (
            self._plans[mode]
        )
        self.depends = self.depends_by_mode[mode]
        self.feedthrough = bool(self._ft_idx)

    def set_inputs(self, comps: list[FMUComponent]) -> None:
        if not self.in_names:
            return
        v = self._in_val
        for i, link in enumerate(self.in_links):
            v[i] = comps[link.src].out_val[link.src_slot] * link.factor + link.offset
        status = self._raw_set(self._c, self._in_vr, len(v), v)
        if status > 1:
            raise FMUStatusError(self, "fmi2SetReal", status)

    def get_state_outputs(self) -> None:
        """Read the connected outputs that depend on no input (valid in any order)."""
        if self._st_idx:
            status = self._raw_get(self._c, self._st_vr, len(self._st_idx), self._st_val)
            if status > 1:
                raise FMUStatusError(self, "fmi2GetReal", status)
            ov, sv = self.out_val, self._st_val
            for k, i in enumerate(self._st_idx):
                ov[i] = sv[k]

    def get_outputs(self) -> None:
        """Read the connected feed-through outputs (after the inputs were set)."""
        if self._ft_idx:
            status = self._raw_get(self._c, self._ft_vr, len(self._ft_idx), self._ft_val)
            if status > 1:
                raise FMUStatusError(self, "fmi2GetReal", status)
            ov, fv = self.out_val, self._ft_val
            for k, i in enumerate(self._ft_idx):
                ov[i] = fv[k]

    def do_step(self, t: float, h: float) -> None:
        status = self._raw_step(self._c, t, h, 1)
        if status > 1:
            raise FMUStatusError(self, "fmi2DoStep", status)

    def terminate(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - best effort on the way out
            pass
        try:
            self.fmu.freeInstance()
        except Exception:  # noqa: BLE001
            pass


def _check_swap(comp_decl, md, fmu_path: Path) -> None:
    """A swapped-in FMU must have every connector of the component, same causality, unit."""
    byname = {v.name: v for v in md.modelVariables}
    for con in comp_decl.connectors.values():
        var = byname.get(con.name)
        if var is None:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: the FMU has no variable {con.name!r} "
                f"(connector {con.kind}) that the system connects"
            )
        if var.causality != con.kind:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: {con.name!r} is {var.causality} in the FMU "
                f"but {con.kind} in the system"
            )
        u1, u2 = _unit_of(var) or "1", con.unit or "1"
        try:
            ok = compatible(u1, u2)
        except UnitError:
            ok = u1 == u2
        if not ok:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: {con.name!r} has unit {u1!r} in the FMU but "
                f"{u2!r} in the system"
            )


def resolve_ssd(ssp: str | Path, variant: str | None, workdir: Path) -> tuple[Path, Path]:
    """(ssd file, archive root) for an .ssp archive or an unpacked directory."""
    ssp = Path(ssp)
    if ssp.is_file():
        from ..ssp.archive import extract_ssp

        root = workdir / "ssp"
        extract_ssp(ssp, root)
    elif ssp.is_dir():
        root = ssp
    else:
        raise MasterError(f"SSP {ssp} not found (give an .ssp archive or an SSP directory)")
    if variant in (None, "", "default"):
        cands = [root / "SystemStructure.ssd"]
    else:
        cands = [root / f"{variant}.ssd", root / "variants" / f"{variant}.ssd"]
    for c in cands:
        if c.is_file():
            return c, root
    found = sorted(p.stem for p in root.glob("*.ssd")) + sorted(
        p.stem for p in root.glob("variants/*.ssd")
    )
    raise MasterError(f"variant {variant or 'default'!r} not in {ssp}; variants there: {found}")


class CoSimSystem:
    """A loaded SSP system: FMUs instantiated, parameters applied, connections resolved.

    ``parameters``: overrides ``{"component.variable": value}`` (value in the variable's
    unit, or a string with a unit such as ``"50 kg"``); ``swaps``: ``{"component": fmu}``;
    ``algorithm``: "gauss-seidel" (default: chains resolved at each communication point
    in feed-through order) or "jacobi" (outputs of the previous point only, as libcosim).
    """

    def __init__(
        self,
        ssp: str | Path,
        variant: str | None = None,
        parameters: dict[str, object] | None = None,
        swaps: dict[str, str | Path] | None = None,
        loop_tol: float = 1e-12,
        loop_max_iter: int = 100,
        algorithm: str = "gauss-seidel",
    ):
        if algorithm not in ("gauss-seidel", "jacobi"):
            raise MasterError(f"algorithm {algorithm!r}: choose 'gauss-seidel' or 'jacobi'")
        self.algorithm = algorithm
        self._tmp = Path(tempfile.mkdtemp(prefix="ftv_master_"))
        self.components: list[FMUComponent] = []
        try:
            self._load(ssp, variant, parameters or {}, swaps or {}, loop_tol, loop_max_iter)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ setup
    def _load(self, ssp, variant, parameters, swaps, loop_tol, loop_max_iter):
        ssd_path, root = resolve_ssd(ssp, variant, self._tmp)
        self.structure: SystemStructure = read_ssd(ssd_path, root)
        self.loop_tol, self.loop_max_iter = loop_tol, loop_max_iter
        for name in swaps:
            if name not in self.structure.components:
                raise MasterError(
                    f"--swap {name}=...: the system has no component {name!r} "
                    f"(components: {sorted(self.structure.components)})"
                )
        self.index: dict[str, int] = {}
        for name, decl in self.structure.components.items():
            if name in swaps:
                path = Path(swaps[name]).resolve()
                if not path.is_file():
                    raise MasterError(f"--swap {name}={path}: file not found")
                try:
                    md = read_model_description(str(path), validate=False)
                except Exception as exc:  # noqa: BLE001
                    raise MasterError(f"--swap {name}={path}: not a readable FMU: {exc}") from None
                _check_swap(decl, md, path)
            else:
                path = (ssd_path.parent / decl.source).resolve()
                if not path.is_file():
                    path = (root / decl.source).resolve()
            comp = FMUComponent(name, path, self._tmp)
            self._check_connectors(decl, comp)
            self.index[name] = len(self.components)
            self.components.append(comp)
        self._connect()
        self._orders = {}
        for mode in ("init", "step"):
            for comp in self.components:
                comp.use(mode)
            self._order()
            self._orders[mode] = (self.groups, self.loops)
        self._use("step")
        self._parameter_sets = {
            name: [p for ssv in decl.parameter_sets for p in self._read_ssv(ssv)]
            for name, decl in self.structure.components.items()
        }
        self._overrides = dict(parameters)
        for key in self._overrides:
            self._split(key)
        self.time = self.structure.start_time
        self.mode = "instantiated"

    def _read_ssv(self, path: Path):
        if not path.is_file():
            raise MasterError(f"parameter set {path} not found (referenced by the .ssd)")
        return read_ssv(path)

    def _check_connectors(self, decl, comp: FMUComponent) -> None:
        for con in decl.connectors.values():
            var = comp.vars.get(con.name)
            if var is None:
                raise SSDError(
                    f"{self.structure.path}: connector {decl.name}.{con.name} has no variable in "
                    f"{comp.path.name}"
                )
            if _CAUSALITY_KIND.get(var.causality) != con.kind:
                raise SSDError(
                    f"{self.structure.path}: connector {decl.name}.{con.name} is {con.kind} but "
                    f"the FMU variable is {var.causality}"
                )

    def _connect(self) -> None:
        for comp in self.components:
            comp.in_names, comp.in_links, comp.out_names = [], [], []
        slots: dict[tuple[int, str], int] = {}
        pending = []
        for conn in self.structure.connections:
            s = self.index[conn.start_element]
            e = self.index[conn.end_element]
            src, dst = self.components[s], self.components[e]
            sv, dv = src.vars[conn.start_connector], dst.vars[conn.end_connector]
            if sv.causality not in ("output", "calculatedParameter") or dv.causality != "input":
                raise SSDError(
                    f"{self.structure.path}:{conn.line}: connection {conn.start_element}."
                    f"{conn.start_connector} -> {conn.end_element}.{conn.end_connector} must go "
                    f"from an output to an input (got {sv.causality} -> {dv.causality})"
                )
            if sv.type != "Real" or dv.type != "Real":
                raise SSDError(f"{self.structure.path}:{conn.line}: only Real connections")
            su, du = _unit_of(sv) or "1", _unit_of(dv) or "1"
            factor, offset = 1.0, 0.0
            if su != du:
                try:
                    if not compatible(su, du):
                        raise UnitError("")
                    factor = convert(1.0, su, du) - convert(0.0, su, du)
                    offset = convert(0.0, su, du)
                except UnitError:
                    raise SSDError(
                        f"{self.structure.path}:{conn.line}: unit mismatch: {conn.start_element}."
                        f"{conn.start_connector} [{su}] cannot connect to {conn.end_element}."
                        f"{conn.end_connector} [{du}]"
                    ) from None
            key = (s, conn.start_connector)
            if key not in slots:
                slots[key] = len(src.out_names)
                src.out_names.append(conn.start_connector)
            if conn.end_connector in dst.in_names:
                raise SSDError(
                    f"{self.structure.path}:{conn.line}: input {conn.end_element}."
                    f"{conn.end_connector} is connected twice"
                )
            pending.append((dst, conn.end_connector, _Link(s, slots[key], factor, offset)))
        for dst, name, link in pending:
            dst.in_names.append(name)
            dst.in_links.append(link)
        for comp in self.components:
            comp.finalize_buffers()

    def _order(self) -> None:
        """Topological order of the feed-through graph; SCCs (algebraic loops) grouped."""
        n = len(self.components)
        succ: list[set[int]] = [set() for _ in range(n)]
        for e, comp in enumerate(self.components):
            for link in comp.in_links:
                src = self.components[link.src]
                if src.depends.get(src.out_names[link.src_slot]):  # changes with its inputs
                    succ[link.src].add(e)
        # Tarjan's SCC, then order SCCs topologically
        index, low, on, stack, sccs = {}, {}, set(), [], []
        counter = [0]

        def strong(v):
            index[v] = low[v] = counter[0]
            counter[0] += 1
            stack.append(v)
            on.add(v)
            for w in succ[v]:
                if w not in index:
                    strong(w)
                    low[v] = min(low[v], low[w])
                elif w in on:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                grp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    grp.append(w)
                    if w == v:
                        break
                sccs.append(sorted(grp))

        for v in range(n):
            if v not in index:
                strong(v)
        sccs.reverse()  # Tarjan yields reverse topological order
        self.groups = sccs
        self.loops = [g for g in sccs if len(g) > 1 or g[0] in succ[g[0]]]

    def _use(self, mode: str) -> None:
        for comp in self.components:
            comp.use(mode)
        self.groups, self.loops = self._orders[mode]

    @staticmethod
    def _split(key: str) -> tuple[str, str]:
        if "." not in key:
            raise MasterError(f"parameter {key!r} must be written component.variable")
        return tuple(key.split(".", 1))  # type: ignore[return-value]

    # ------------------------------------------------------------------ values
    def _set_value(self, comp: FMUComponent, name: str, value, unit: str | None, origin: str):
        var = comp.vars.get(name)
        if var is None:
            raise MasterError(
                f"{origin}: component {comp.name!r} has no variable {name!r} "
                f"(variables: {', '.join(sorted(comp.vars))})"
            )
        vr = [var.valueReference]
        if var.type == "Real":
            if isinstance(value, str):
                try:
                    value = _parse_setting(value, _unit_of(var) or "1")
                except (UnitError, ValueError) as exc:
                    raise MasterError(f"{origin}: {comp.name}.{name} = {value!r}: {exc}") from None
            elif unit and (_unit_of(var) or "1") != unit:
                try:
                    value = convert(float(value), unit, _unit_of(var) or "1")
                except UnitError as exc:
                    raise MasterError(f"{origin}: {comp.name}.{name}: {exc}") from None
            value = float(value)
            if math.isnan(value):
                raise MasterError(f"{origin}: {comp.name}.{name} is NaN")
            comp.fmu.setReal(vr, [value])
        elif var.type in ("Integer", "Enumeration"):
            comp.fmu.setInteger(vr, [int(value)])
        elif var.type == "Boolean":
            if isinstance(value, str):
                value = value.lower() in ("1", "true", "yes", "on")
            comp.fmu.setBoolean(vr, [bool(value)])
        else:
            comp.fmu.setString(vr, [str(value)])

    def set(self, key: str, value, unit: str | None = None) -> None:
        cname, vname = self._split(key)
        if cname not in self.index:
            raise MasterError(f"no component {cname!r} (components: {sorted(self.index)})")
        self._set_value(self.components[self.index[cname]], vname, value, unit, "set")

    def get(self, key: str) -> float:
        cname, vname = self._split(key)
        comp = self.components[self.index[cname]]
        var = comp.vars[vname]
        if var.type == "Real":
            return comp.fmu.getReal([var.valueReference])[0]
        if var.type == "Boolean":
            return float(comp.fmu.getBoolean([var.valueReference])[0])
        return float(comp.fmu.getInteger([var.valueReference])[0])

    def _plan(self, keys: list[str]):
        """Group keys by component: [(component, vr array, value array, key indices)]."""
        by_comp: dict[int, list[tuple[int, int]]] = {}
        for i, key in enumerate(keys):
            cname, vname = self._split(key)
            if cname not in self.index or vname not in self.components[self.index[cname]].vr:
                raise MasterError(f"the system has no variable {key!r}")
            c = self.index[cname]
            by_comp.setdefault(c, []).append((i, self.components[c].vr[vname]))
        plan = []
        for c, items in by_comp.items():
            vrs = (ctypes.c_uint * len(items))(*[vr for _, vr in items])
            vals = (ctypes.c_double * len(items))()
            plan.append((self.components[c], vrs, vals, [i for i, _ in items]))
        return plan

    def vr_setter(self, keys: list[str]):
        """A fast setter for many Real variables: returns f(values)."""
        plan = self._plan(keys)

        def setter(values):
            for comp, vrs, vals, idx in plan:
                for k, i in enumerate(idx):
                    vals[k] = values[i]
                status = comp._raw_set(comp._c, vrs, len(idx), vals)
                if status > 1:
                    raise FMUStatusError(comp, "fmi2SetReal", status)

        return setter

    def vr_getter(self, keys: list[str]):
        """A fast getter for many Real variables: returns f() -> list of values."""
        plan = self._plan(keys)
        n = len(keys)

        def getter():
            out = [0.0] * n
            for comp, vrs, vals, idx in plan:
                status = comp._raw_get(comp._c, vrs, len(idx), vals)
                if status > 1:
                    raise FMUStatusError(comp, "fmi2GetReal", status)
                for k, i in enumerate(idx):
                    out[i] = vals[k]
            return out

        return getter

    # ------------------------------------------------------------------ running
    def initialize(self, start_time: float | None = None, stop_time: float | None = None):
        """Apply parameter sets and overrides, enter initialization mode, propagate.

        The system stays in initialization mode (where a trim may set states and
        inputs and read derivatives) until ``exit_initialization``.
        """
        t0 = self.structure.start_time if start_time is None else start_time
        for comp in self.components:
            comp.fmu.setupExperiment(startTime=t0, stopTime=stop_time)
            for p in self._parameter_sets[comp.name]:
                self._set_value(comp, p.name, p.value, p.unit, f"parameter set of {comp.name}")
        for key, value in self._overrides.items():
            cname, vname = self._split(key)
            if cname not in self.index:
                raise MasterError(
                    f"--set {key}: no component {cname!r} (components: {sorted(self.index)})"
                )
            self._set_value(self.components[self.index[cname]], vname, value, None, f"--set {key}")
        for comp in self.components:
            self._call(comp, "enterInitializationMode")
        self.time = t0
        self.mode = "initialization"
        self._use("init")
        self.propagate()

    def reset(self) -> None:
        """fmi2Reset every FMU and initialize again (parameter sets and overrides applied):
        the system is back in initialization mode at the start time."""
        for comp in self.components:
            self._call(comp, "reset")
        self._trim_plant = None
        self.initialize()

    def exit_initialization(self) -> None:
        for comp in self.components:
            self._call(comp, "exitInitializationMode")
        self.mode = "stepping"
        self._use("step")
        self.propagate()

    def _call(self, comp: FMUComponent, method: str, *args):
        try:
            return getattr(comp.fmu, method)(*args)
        except Exception as exc:  # fmpy raises FMICallException on fmi2Error/fmi2Fatal
            raise MasterError(
                f"component {comp.name!r} ({comp.path.name}) failed in {method} at "
                f"t = {self.time:g} s: {exc}"
            ) from None

    def propagate(self) -> None:
        """Make every connected input consistent with the outputs at the current instant."""
        comps = self.components
        try:
            for comp in comps:
                comp.get_state_outputs()
            for grp in self.groups:
                if grp in self.loops:
                    self._solve_loop(grp)
                else:
                    comp = comps[grp[0]]
                    comp.set_inputs(comps)
                    comp.get_outputs()
        except MasterError:
            raise
        except Exception as exc:
            raise MasterError(f"propagation at t = {self.time:g} s failed: {exc}") from None

    def _solve_loop(self, grp: list[int]) -> None:
        comps = self.components
        prev = None
        for c in grp:  # start the iteration from the values the FMUs hold now
            comps[c].get_outputs()
        for _ in range(self.loop_max_iter):
            for c in grp:
                comps[c].set_inputs(comps)
                comps[c].get_outputs()
            cur = [v for c in grp for v in comps[c].out_val]  # copies of the values
            if prev is not None:
                err = max(
                    (abs(a - b) / max(1.0, abs(b)) for a, b in zip(cur, prev, strict=True)),
                    default=0.0,
                )
                if err <= self.loop_tol:
                    return
            prev = cur
        names = [comps[c].name for c in grp]
        raise AlgebraicLoopError(
            f"algebraic loop through {names} did not converge to {self.loop_tol:g} in "
            f"{self.loop_max_iter} iterations at t = {self.time:g} s"
        )

    def propagate_jacobi(self) -> None:
        """Jacobi coupling (as libcosim's fixed-step algorithm): every connected output as
        the FMUs hold it now, then every input; no chain is resolved at the instant."""
        comps = self.components
        try:
            for comp in comps:
                comp.get_state_outputs()
                comp.get_outputs()
            for comp in comps:
                comp.set_inputs(comps)
        except MasterError:
            raise
        except Exception as exc:
            raise MasterError(f"propagation at t = {self.time:g} s failed: {exc}") from None

    def step(self, h: float) -> None:
        """Advance every FMU by h (inputs held), then propagate at the new instant."""
        t = self.time
        for comp in self.components:
            try:
                comp.do_step(t, h)
            except FMUStatusError as exc:
                raise MasterError(f"{exc} at t = {t:g} s (h = {h:g} s)") from None
        self.time = t + h
        if self.algorithm == "jacobi":
            self.propagate_jacobi()
        else:
            self.propagate()

    def output_names(self) -> list[tuple[str, str]]:
        """Every output connector of every component: (component.name, unit)."""
        out = []
        for comp in self.components:
            for v in comp.md.modelVariables:
                if v.causality == "output" and v.type == "Real":
                    out.append((f"{comp.name}.{v.name}", _unit_of(v) or "1"))
        return out

    def simulate(
        self,
        stop_time: float,
        step: float,
        out: str | Path | None = None,
        record: list[str] | None = None,
        progress: bool = True,
        initialized: bool = False,
    ) -> dict:
        """Run from the start time to ``stop_time`` with communication step ``step``.

        Records ``record`` (default: every output) at each communication point to ``out``
        (CSV) and returns {"final": {...}, "steps": N, "wall_s": t, "csv": path}.
        """
        if not (step > 0 and math.isfinite(step)):
            raise MasterError(f"--step {step!r}: the communication step must be positive")
        if not initialized:
            self.initialize(stop_time=stop_time)
        if self.mode == "initialization":
            self.exit_initialization()
        if not (stop_time > self.time):
            raise MasterError(f"--stop-time {stop_time!r} must be after the start {self.time}")
        names = [n for n, _ in self.output_names()] if record is None else list(record)
        units = dict(self.output_names())
        getter = self.vr_getter(names)
        writer = (
            ResultWriter(out, [("time", "s")] + [(n, units.get(n, "1")) for n in names])
            if out is not None
            else None
        )
        n_steps = int(round((stop_time - self.time) / step))
        t_start = time.perf_counter()
        last_bar = t_start
        rows = []
        try:
            row = getter()
            rows.append([self.time, *row])
            if writer:
                writer.write(rows[-1])
            t0 = self.time
            for k in range(1, n_steps + 1):
                self.step(step)
                self.time = t0 + k * step  # no drift from repeated addition
                row = getter()
                rows.append([self.time, *row])
                if writer:
                    writer.write(rows[-1])
                now = time.perf_counter()
                if progress and now - t_start > 1.0 and now - last_bar > 0.2:
                    last_bar = now
                    frac = k / n_steps
                    bar = "#" * int(30 * frac)
                    print(
                        f"\r[{bar:<30}] {100 * frac:5.1f}%  t = {self.time:.2f} s",
                        end="",
                        file=sys.stderr,
                    )
        except BaseException as exc:
            if writer:
                kept = writer.close(complete=False, error=str(exc))
                if isinstance(exc, MasterError):
                    raise MasterError(
                        f"{exc} (results up to t = {self.time:g} s kept in {kept})"
                    ) from None
            raise
        if progress and time.perf_counter() - t_start > 1.0:
            print(file=sys.stderr)
        wall = time.perf_counter() - t_start
        csv_path = writer.close(complete=True) if writer else None
        return {
            "final": dict(zip(names, rows[-1][1:], strict=True)),
            "steps": n_steps,
            "wall_s": wall,
            "csv": str(csv_path) if csv_path else None,
            "rows": rows,
            "names": names,
        }

    def close(self) -> None:
        for comp in self.components:
            comp.terminate()
        self.components = []
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
