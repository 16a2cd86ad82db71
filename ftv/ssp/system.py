"""The system composition, read from its one catalog ``ftv/data/ctat/system.toml``.

Which FMU is built from which component script, which FMU is which instance, the
connections, the parameter sets, the open-loop and the closed-loop variants: every module
that needs one of these facts reads it here (the SSP writer, the closed-loop writer, the FMU
build, the study spec, the swap study, the mission flight, the report), so a variant is
named and described in one place. Connectors are not in the catalog: the SSP writer reads
them from the FMUs (docs/CONNECTORS.md), so the catalog cannot disagree with the FMUs
about kinds, types or units; it checks instead that every name it uses is defined in it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..core.vehicle import CTAT_DIR, SYSTEM_FILE, Parameter

#: the catalog of the CTAT system
SYSTEM_TOML = CTAT_DIR / SYSTEM_FILE
#: what the CTAT catalog's text parsed to, kept beside this package's bytecode (issue 30:
#: tomllib's import and the parse were ~36 M instructions of every process, the JSON
#: ~1 M); used only for the exact text (its SHA-256) and the same Python (tomllib's
#: version), written (atomically) when it was missing or stale, as Python writes bytecode;
#: trusted as Python trusts the bytecode beside it (who can write that folder can write the
#: code), but a snapshot the catalog's checks refuse is parsed again and replaced
SNAPSHOT = Path(__file__).resolve().parent / "__pycache__" / "system_toml.json"
#: the largest snapshot read (the CTAT's is ~7 kB): anything larger is parsed again
SNAPSHOT_MAX_BYTES = 1 << 20


class SystemCatalogError(ValueError):
    """The system catalog is malformed (the message names the file, the entry and the fix)."""


@dataclass(frozen=True)
class Variant:
    """One system variant: an .ssd file at the SSP root and the FMU of each instance.

    ``choices``: instance -> option (``coflow_map = "tabulated"``, ...), the catalog's
    ``[options]``; ``summary``: the report's words for the variant; ``note``: what the
    variant is for, where the catalog says (``the seed's trim assumptions``)."""

    name: str
    file: str
    models: Mapping[str, str]
    description: str
    ssd_name: str = ""
    choices: Mapping[str, str] = field(default_factory=dict)
    summary: str = ""
    note: str = ""


@dataclass(frozen=True)
class ParameterSetSpec:
    """A parameter set (.ssv in ``resources/``) and the component it is bound to.

    ``vehicle_files``: data files whose parameters bind to FMU parameters of the same
    name (the last part of the dotted name: ``mass.m`` -> ``m``). ``caller``: the set's
    values come from an argument of :func:`ftv.ssp.write.write_ssp_directory` instead
    (``controls`` or ``initial_state``), keyed by parameter name or by the output it sets
    (the parameter named output + ``alias_suffix``: ``throttle_L`` -> ``throttle_L_cmd``).
    ``expected``: parameters the set should hold (docs/CONNECTORS.md); a warning says
    which of them the FMU or the data lack.
    """

    name: str
    instance: str
    description: str
    vehicle_files: tuple[str, ...] = ()
    caller: str | None = None
    alias_suffix: str = ""
    expected: tuple[str, ...] = ()

    @property
    def file(self) -> str:
        return f"resources/{self.name}.ssv"


@dataclass(frozen=True)
class ClosedLoop:
    """The closed-loop variants: ``open_loop`` (variant -> the open-loop variant it is
    written from) with ``replaces`` swapped for ``instance`` (FMU ``model``), whose outputs
    take its connections; ``feedback``: (startElement, startConnector) connected to the
    input of the same name; ``parameter_set``: the .ssv the instance binds;
    ``starts_at_trim``: the engine instance whose spools start at the trim's (bound in
    every variant's set: ftv.ssp.engine_start)."""

    instance: str
    model: str
    replaces: str
    parameter_set: str
    feedback: tuple[tuple[str, str], ...]
    open_loop: Mapping[str, str]
    starts_at_trim: str


@dataclass(frozen=True)
class SystemCatalog:
    """The whole composition; see the module docstring and ``system.toml``."""

    name: str
    #: FMU model -> component script in components/
    models: Mapping[str, str]
    #: instance -> FMU model of the default variant, in SSD order
    default_models: Mapping[str, str]
    #: instance -> option -> (model, label)
    options: Mapping[str, Mapping[str, tuple[str, str]]]
    connections: tuple[tuple[str, str, str, str], ...]
    parameter_sets: tuple[ParameterSetSpec, ...]
    variants: Mapping[str, Variant]
    closed_loop: ClosedLoop
    #: numbers with value/unit/source: experiment.stop_time, start.speed, ...
    numbers: Mapping[str, Parameter]
    #: instance -> option -> what the option assumes (``[options]`` description)
    option_descriptions: Mapping[str, Mapping[str, str]] = field(default_factory=dict)

    def si(self, name: str) -> float:
        """A number of the catalog (``"start.speed"``) in SI units."""
        return self.numbers[name].si()[0]

    def label(self, variant: str, instance: str) -> str:
        """The table label of ``variant``'s option for ``instance`` (``"engine bleed"``)."""
        return self.options[instance][self.variants[variant].choices[instance]][1]

    def conventions(self, variant: str) -> dict[str, dict[str, str]]:
        """What ``variant`` assumes, per instance it chooses for (co-flow map, air supply,
        the thrust the nozzle turns): ``{instance: {"option", "model", "label",
        "description"}}`` from ``[options]``. A closed-loop variant: those of the open-loop
        variant it is written from, and the instance its autopilot replaces. KeyError if
        the catalog has no such variant."""
        cl = self.closed_loop
        base = cl.open_loop.get(variant, variant)
        out = {
            inst: {
                "option": opt,
                "model": self.options[inst][opt][0],
                "label": self.options[inst][opt][1],
                "description": self.option_descriptions.get(inst, {}).get(opt, ""),
            }
            for inst, opt in self.variants[base].choices.items()
        }
        if variant in cl.open_loop:
            out[cl.replaces] = {
                "option": cl.instance,
                "model": cl.model,
                "label": cl.instance,
                "description": f"{cl.model} in place of {cl.replaces} (closed loop)",
            }
        return out

    def variant_line(self, variant: str, conventions: Mapping | None = None) -> str:
        """One line of what ``variant`` assumes (``ftv trim`` output, ``--help`` lists), with
        the catalog's note; ``conventions``: those of a run that changed some (a --swap, a
        --set; see ``ftv.trim.api.variant_of``), without the note."""
        conv = self.conventions(variant) if conventions is None else conventions
        text = "; ".join(c["description"] or c["label"] for c in conv.values())
        note = self.variants[variant].note if variant in self.variants else ""
        return f"{text}: {note}" if note and conventions is None else text

    def variant_named(self, ssd_name: str) -> str | None:
        """The variant whose .ssd carries the name ``ssd_name`` (its root's ``name``:
        ``CTAT-external-air`` -> ``external-air``, ``CTAT-closed-loop`` -> ``closed-loop``),
        so that a one-variant archive (``ssp/variants/<variant>.ssp``, whose
        SystemStructure.ssd is that variant) is known for what it is; None if none is."""
        names = {v.ssd_name: n for n, v in self.variants.items()}
        names |= {f"{self.name}-{n}": n for n in self.closed_loop.open_loop}
        return names.get(ssd_name)

    def variant_of(self, **choices: str) -> str:
        """The open-loop variant that makes ``choices`` (instance=option), the others as
        the default variant makes them; KeyError if none does."""
        want = {**self.variants["default"].choices, **choices}
        for v in self.variants.values():
            if dict(v.choices) == want:
                return v.name
        raise KeyError(f"no variant of {self.name} makes {choices}")


def _number(table: dict, section: str, key: str, where: str) -> Parameter:
    entry = table.get(section, {}).get(key)
    if not (isinstance(entry, dict) and {"value", "unit", "source"} <= set(entry)):
        raise SystemCatalogError(
            f"{where}: [{section}] {key} must be {{ value = ..., unit = ..., source = ... }}"
        )
    return Parameter(
        f"{section}.{key}", entry["value"], entry["unit"], entry["source"],
        entry.get("description", ""), where,
    )  # fmt: skip


def _variants(data: dict, name: str, default_models: dict, options: dict, where: str):
    out: dict[str, Variant] = {}
    for vname, v in data.get("variants", {}).items():
        choices = dict(v.get("choices", {}))
        models = dict(default_models)
        for inst, opt in choices.items():
            if opt not in options.get(inst, {}):
                raise SystemCatalogError(
                    f"{where}: variant {vname!r} chooses {inst} = {opt!r}, which [options."
                    f"{inst}] does not define ({', '.join(options.get(inst, {})) or 'none'})"
                )
            models[inst] = options[inst][opt][0]
        ssd_name = name if vname == "default" else f"{name}-{vname}"
        out[vname] = Variant(
            vname, v["file"], models, v["description"], ssd_name, choices, v.get("summary", ""),
            v.get("note", ""),
        )  # fmt: skip
    if "default" not in out:
        raise SystemCatalogError(f"{where}: no [variants.default]")
    return out


def _check_names(cat: SystemCatalog, where: str) -> None:
    """Every model and instance the catalog uses is one it defines."""
    problems = [
        f"model {m!r} of {what} has no entry in [models]"
        for what, m in [(f"instance {i}", m) for i, m in cat.default_models.items()]
        + [(f"option {i}.{o}", mod) for i, os in cat.options.items() for o, (mod, _) in os.items()]
        + [("[closed_loop]", cat.closed_loop.model)]
        if m not in cat.models
    ]
    instances = set(cat.default_models)
    problems += [
        f"connection {se}.{sc} -> {ee}.{ec} names an instance not in [instances]"
        for se, sc, ee, ec in cat.connections
        if se not in instances or ee not in instances
    ]
    problems += [
        f"parameter set {s.name} binds to {s.instance!r}, not in [instances]"
        for s in cat.parameter_sets
        if s.instance not in instances
    ]
    problems += [
        f"closed-loop variant {c!r} is written from {o!r}, not in [variants]"
        for c, o in cat.closed_loop.open_loop.items()
        if o not in cat.variants
    ]
    if cat.closed_loop.starts_at_trim not in instances:
        problems.append(f"[closed_loop] starts_at_trim {cat.closed_loop.starts_at_trim!r} "
                        "is not in [instances]")  # fmt: skip
    if problems:
        raise SystemCatalogError(f"{where}: " + "; ".join(problems) + "; fix the catalog")


def _snapshot_key(text: str) -> list[str]:
    return [hashlib.sha256(text.encode("utf-8")).hexdigest(), sys.version]


def _read_snapshot(text: str) -> dict | None:
    """What ``text`` parsed to, from :data:`SNAPSHOT` if it holds this text's (None: not).
    Only a regular file of at most :data:`SNAPSHOT_MAX_BYTES`, not through a link, is read
    (:func:`ftv.inputs.read_bytes`: a FIFO or a device in its place would hang or fill
    the memory)."""
    from ..inputs import read_bytes

    try:
        raw = read_bytes(SNAPSHOT, "catalog snapshot", SNAPSHOT_MAX_BYTES, follow=False)
        snap = json.loads(raw)
    except (ValueError, RecursionError):  # (InputError; JSON nested past the limit)
        return None
    if not isinstance(snap, dict) or snap.get("key") != _snapshot_key(text):
        return None
    data = snap.get("data")
    return data if isinstance(data, dict) else None


def _write_snapshot(text: str, data: dict) -> None:
    """Keep what ``text`` parsed to in :data:`SNAPSHOT`, if JSON carries it exactly (no
    TOML date, no nan), the folder can be written and Python writes bytecode (not with
    ``PYTHONDONTWRITEBYTECODE`` / ``-B``); else nothing is written."""
    if sys.dont_write_bytecode:
        return
    try:
        payload = json.dumps({"key": _snapshot_key(text), "data": data}, allow_nan=False)
        if json.loads(payload)["data"] != data:
            return
        SNAPSHOT.parent.mkdir(exist_ok=True)
        tmp = SNAPSHOT.with_name(f"{SNAPSHOT.name}.{os.getpid()}.tmp")
    except (OSError, TypeError, ValueError):
        return
    try:
        tmp.write_text(payload, encoding="utf-8")
        os.replace(tmp, SNAPSHOT)  # (a reader sees the old file or the new one, whole)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink()


def _parse(path: Path, where: str, fresh: bool = False) -> dict:
    """The TOML of the catalog ``path`` (the CTAT's: from :data:`SNAPSHOT` when it holds
    this very text and not ``fresh``, else parsed and kept there; tomllib is imported only
    to parse)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SystemCatalogError(f"{where}: cannot read the system catalog: {exc}") from None
    default = path.resolve() == SYSTEM_TOML
    data = _read_snapshot(text) if default and not fresh else None
    if data is not None:
        return data
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SystemCatalogError(f"{where}: cannot read the system catalog: {exc}") from None
    if default:
        _write_snapshot(text, data)
    return data


def load_system(path: str | Path = SYSTEM_TOML) -> SystemCatalog:
    """Read and check a system catalog (default: the CTAT's ``system.toml``)."""
    path = Path(path)
    where = str(path)
    try:
        return _catalog(_parse(path, where), path, where)
    except Exception:  # noqa: BLE001 (any refusal: the snapshot's data may be the cause)
        if path.resolve() != SYSTEM_TOML:
            raise
    # a snapshot that carries this text's key but data the checks refuse (damaged, or
    # written by another version of this module): the text's own parse decides, and
    # replaces it; a catalog that is itself wrong is refused by this second reading
    return _catalog(_parse(path, where, fresh=True), path, where)


def _catalog(data: dict, path: Path, where: str) -> SystemCatalog:
    """The checked catalog of the parsed TOML ``data`` of ``path``."""
    try:
        name = data["system"]["name"]
        default_models = dict(data["instances"])
        options = {
            inst: {o: (e["model"], e["label"]) for o, e in opts.items()}
            for inst, opts in data.get("options", {}).items()
        }
        option_descriptions = {
            inst: {o: e.get("description", "") for o, e in opts.items()}
            for inst, opts in data.get("options", {}).items()
        }
        connections = tuple(
            (c["from"], n, c["to"], n) for c in data["connections"] for n in c["connectors"]
        )
        parameter_sets = tuple(
            ParameterSetSpec(
                s["name"],
                s["instance"],
                s["description"],
                tuple(s.get("vehicle_files", ())),
                s.get("caller"),
                s.get("alias_suffix", ""),
                tuple(s.get("expected", ())),
            )  # fmt: skip
            for s in data["parameter_sets"]
        )
        cl = data["closed_loop"]
        closed_loop = ClosedLoop(
            cl["instance"], cl["model"], cl["replaces"], cl["parameter_set"],
            tuple((f["from"], n) for f in cl["feedback"] for n in f["connectors"]),
            dict(cl["variants"]), cl["starts_at_trim"],
        )  # fmt: skip
        models = dict(data["models"])
    except (KeyError, TypeError, AttributeError) as exc:
        raise SystemCatalogError(f"{where}: missing or malformed entry {exc}") from None
    numbers = {
        f"{s}.{k}": _number(data, s, k, path.name)
        for s in ("experiment", "start")
        for k in data.get(s, {})
    }
    cat = SystemCatalog(
        name,
        models,
        default_models,
        options,
        connections,
        parameter_sets,
        _variants(data, name, default_models, options, where),
        closed_loop,
        numbers,
        option_descriptions,
    )
    _check_names(cat, where)
    return cat


#: the CTAT system, read once
SYSTEM = load_system()
SYSTEM_NAME = SYSTEM.name
INSTANCES = tuple(SYSTEM.default_models)
DEFAULT_MODELS = SYSTEM.default_models
VARIANTS = SYSTEM.variants
CONNECTIONS = SYSTEM.connections
PARAMETER_SETS = SYSTEM.parameter_sets
CLOSED_LOOP = SYSTEM.closed_loop
