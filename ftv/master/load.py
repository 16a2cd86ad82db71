"""Loading an SSP system, as a line of steps, each done once by one module (issue 32):

1. :func:`unpack` (:mod:`.unpack`): an .ssp archive's files but its FMUs unpacked into
   the private work folder (or an SSP folder checked), the variant's .ssd found;
2. :func:`read` (:mod:`.ssd`): the .ssd and the parameter sets (.ssv) it binds;
3. :func:`resolve` (:mod:`.sources`): the FMU file of every component (inside the SSP)
   and of every swap;
4. :func:`describe` (:mod:`.fmus`): the FMUs the system uses unpacked within one byte
   budget, their modelDescription read and validated;
5. :func:`check` (:mod:`.checks`): connectors, swaps, connections and overrides against
   the FMUs;
6. :func:`instantiate` (:mod:`.adapter`, an FMI 3.0 FMU's :mod:`.adapter3`): the FMU
   instances made and connected, each FMU
   named (``say``), then their code loaded.

Everything that can be refused is refused before step 6 loads the first FMU binary
(loading runs its code). The ZIP layer (:mod:`ftv.ssp.archive`) is used by steps 1 and
4 only; ``tests/test_load_pipeline.py`` traces a load and checks this order.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .adapter import FMUComponent, Link
from .adapter3 import component_class
from .checks import check_connections, check_fmus, check_overrides
from .description_cache import open_descriptions
from .fmu_cache import FMUCache
from .fmus import ArchivedFMUs, FMUFile, read_fmus
from .graph import mode_orders
from .paths import inside, rel
from .provenance import describe_fmu
from .sources import fmu_sources
from .ssd import SystemStructure, read_parameter_sets, read_ssd
from .unpack import Unpacked, unpack_ssp
from .watchdog import Calling


class Loaded:
    """A loaded system, what :class:`~.system.CoSimSystem` runs: the SSP's folder
    ``root`` (an archive's: in the work folder), its ``structure``, ``parameter_sets``
    (component -> its ParameterValues, in binding order), the FMU instances
    ``components`` (instantiated, connected, in the system's order), ``index``
    (component -> its place in ``components``), ``loaded`` (every FMU as the log names
    it: :func:`~.provenance.describe_fmu`), ``fmu_files`` (component -> the FMU file it
    was loaded from), ``orders`` (mode "init"/"step" -> (groups, loops) of the
    propagation). A plain class: see :class:`~.unpack.Unpacked`."""

    __slots__ = ("root", "structure", "parameter_sets", "components", "index", "loaded",
                 "fmu_files", "orders")  # fmt: skip

    def __init__(self, root: Path, structure: SystemStructure, parameter_sets: dict,
                 components: list, loaded: list[dict], orders: dict):  # fmt: skip
        self.root, self.structure, self.parameter_sets = root, structure, parameter_sets
        self.components, self.loaded, self.orders = components, loaded, orders
        self.index = {comp.name: k for k, comp in enumerate(components)}
        self.fmu_files = {comp.name: comp.path for comp in components}


def unpack(ssp: str | Path, variant: str | None, workdir: Path) -> Unpacked:
    """Step 1: the SSP's files but its FMUs, the variant's .ssd."""
    return unpack_ssp(ssp, variant, workdir)


def read(unpacked: Unpacked) -> tuple[SystemStructure, dict[str, list]]:
    """Step 2: the system structure and its parameter sets (taken from the user's cache
    of validated descriptions when it holds them: :mod:`.description_cache`)."""
    cache = open_descriptions(FMUCache.open())
    structure = read_ssd(unpacked.ssd, unpacked.root, cache)
    return structure, read_parameter_sets(structure, unpacked.root, cache)


def resolve(unpacked: Unpacked, structure: SystemStructure, swaps: dict) -> dict:
    """Step 3: component -> (FMU file, source as recorded, swapped?)."""
    return fmu_sources(structure, unpacked.ssd, unpacked.root, swaps, unpacked.packed)


def describe(unpacked: Unpacked, sources: dict, workdir: Path) -> list[FMUFile]:
    """Step 4: the FMUs unpacked (an archive's out of it first) and described."""
    packed = None
    if unpacked.packed is not None:
        packed = ArchivedFMUs(unpacked.ssp, unpacked.root, unpacked.packed, unpacked.stamp)
    return read_fmus(sources, workdir, packed)


def check(structure: SystemStructure, fmus: list[FMUFile], parameters: dict) -> list[tuple]:
    """Step 5: the FMUs against the system; the connections (as
    :func:`~.checks.check_connections` gives them)."""
    check_fmus(structure, fmus)
    links = check_connections(structure, fmus)
    check_overrides(parameters, structure)
    return links


def _connect(components: list[FMUComponent], links: list[tuple]) -> None:
    """Each component's connected inputs and outputs, its buffers made for them."""
    for comp in components:
        comp.in_names, comp.in_links, comp.out_names = [], [], []
    slots: dict[tuple[int, str], int] = {}
    for s, start, e, end, factor, offset in links:
        src = components[s]
        if (s, start) not in slots:
            slots[(s, start)] = len(src.out_names)
            src.out_names.append(start)
        components[e].in_names.append(end)
        components[e].in_links.append(Link(s, slots[(s, start)], factor, offset))
    for comp in components:
        comp.finalize_buffers()


def _announce(say: Callable[[str], None], loaded: list[dict]) -> None:
    for info in loaded:
        backed = "; Python-backed: its code runs in this process"
        say(
            f"loading FMU for component {info['component']!r}: {info['model_name']} "
            f"{info['guid']}, generated by {info['generation_tool'] or '(unnamed tool)'}, "
            f"from {info['source']}" + (backed if info["python_backed"] else "")
        )


def instantiate(ssp, fmus: list[FMUFile], links: list[tuple], workdir: Path, root: Path,
                components: list, *, say, warn, calling) -> tuple[list[dict], dict]:  # fmt: skip
    """Step 6: an instance of every FMU (added to ``components`` as it is made, so that
    the caller can free them on a failure), connected, named (``say``), instantiated;
    (the FMUs as named, the propagation orders)."""
    loaded = []
    for fmu in fmus:
        cls = component_class(fmu.md)
        comp = cls(fmu.name, fmu.path, workdir, warn, instantiate=False,
                   unzipdir=fmu.unzipdir, calling=calling, md=fmu.md)  # fmt: skip
        components.append(comp)
        # an FMU unpacked from an .ssp archive is recorded as archive:member, so that
        # the record does not depend on the (random) work directory
        private = inside(fmu.path, workdir)
        shown = f"{ssp}:{rel(fmu.path, root)}" if private else str(fmu.path)
        # fmu.sha256: the FMU cache's digest when it knows the file (then an archive's
        # member is not unpacked out of the SSP, nor a user's file hashed again)
        info = describe_fmu(comp, fmu.source, fmu.path, shown, fmu.swapped, private=private,
                            known=fmu.sha256)  # fmt: skip
        loaded.append(info)
    _connect(components, links)
    orders = mode_orders(components)
    _announce(say, loaded)  # every check passed: name the FMUs, then load their code
    for comp in components:
        comp.instantiate()
    return loaded, orders


def load(
    ssp: str | Path,
    variant: str | None,
    parameters: dict,
    swaps: dict,
    workdir: Path,
    *,
    say: Callable[[str], None],
    warn: Callable[[str], None] | None = None,
    calling: Calling | None = None,
    components: list | None = None,
) -> Loaded:
    """Load the system ``ssp`` (variant, ``{"component.variable": value}`` overrides
    checked, ``{"component": fmu}`` swaps) into the private folder ``workdir``: steps 1-6
    of the module docstring, in order. ``say``: one line per FMU before its code loads;
    ``warn``: the FMUs' warnings; ``calling``: the record of the FMI call in progress;
    ``components``: the list the instances are added to (default a new one)."""
    components = [] if components is None else components
    calling = Calling() if calling is None else calling
    unpacked = unpack(ssp, variant, workdir)
    structure, parameter_sets = read(unpacked)
    sources = resolve(unpacked, structure, swaps)
    fmus = describe(unpacked, sources, workdir)
    links = check(structure, fmus, parameters)
    loaded, orders = instantiate(ssp, fmus, links, workdir, unpacked.root, components,
                                 say=say, warn=warn, calling=calling)  # fmt: skip
    return Loaded(unpacked.root, structure, parameter_sets, components, loaded, orders)
