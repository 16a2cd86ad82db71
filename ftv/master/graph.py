"""The order in which the master propagates connected values: the direct feed-through
graph of the connected variables and its strongly connected components.

The graph is per variable (``by="variable"``, the default): a node is a connected output
of a component that depends on some of its inputs in the current mode (ModelStructure
``Outputs`` in step mode, ``InitialUnknowns`` at initialization; an output whose
``dependencies`` are not declared depends on every input, as FMI 2.0 says, so an FMU that
declares nothing is ordered as one node per output on all its inputs). An edge ``y -> z``
means ``y`` feeds an input of ``z``'s component that ``z`` depends on: ``z`` must be read
after ``y``. Outputs that depend on no input (states) are read before the propagation
and are no nodes. The strongly connected components of this graph that are cycles are
the algebraic loops; the master iterates a loop over its components (Gauss-Seidel,
``CoSimSystem._solve_loop``), entered at the member whose outputs into the loop depend
least on their inputs (``loop_entry_order``). Every other node is read once, after what
it depends on.

The propagation is a list of steps (:func:`propagation_order`): ``[c]`` writes component
``c``'s connected inputs and reads its feed-through outputs, a loop iterates its members,
and a :class:`WriteOnly` step writes the inputs of a component whose outputs are all read
already (its last inputs arrive later and none of its connected outputs depend on them).
A component may be visited more than once: the CTAT's bleed penalty is read before the
engine (its factors depend on the co-flow, the flight condition and the engine's spool, a
state) and its ``mdot_p`` input, the engine's primary flow, is written after the engine.
A graph per component (``by="component"``, what the master did before issue 30: every
feed-through output of a component depends on every input) makes that a loop; it is kept
as the reference the tests compare the variable graph with.

Tarjan's algorithm (R. Tarjan, SIAM J. Comput. 1(2), 1972), iterative so that a long
chain does not hit Python's recursion limit.
"""

from __future__ import annotations

#: how the graph is built: per connected variable (the default) or per component
GRAPHS = ("variable", "component")


class WriteOnly(tuple):
    """A propagation step ``(c,)`` that writes component ``c``'s connected inputs and
    reads none of its outputs (module docstring); ``late``: the indices of the inputs
    whose sources are read after ``c``'s last visit (None: ``c`` is visited nowhere else),
    the only ones that may have changed since."""

    late: tuple[int, ...] | None = None

    @classmethod
    def of(cls, c: int, late: tuple[int, ...] | None) -> WriteOnly:
        step = cls((c,))
        step.late = late
        return step


def feedthrough_successors(components) -> list[set[int]]:
    """``succ[a]``: the components that read a feed-through output of component ``a``."""
    succ: list[set[int]] = [set() for _ in components]
    for e, comp in enumerate(components):
        for link in comp.in_links:
            src = components[link.src]
            if src.depends.get(src.out_names[link.src_slot]):  # changes with its inputs
                succ[link.src].add(e)
    return succ


def variable_successors(components) -> tuple[list[tuple[int, int]], list[set[int]]]:
    """The variable graph (module docstring): its nodes, (component, connected-output
    slot) of every feed-through connected output, and ``succ[i]``, the nodes that depend
    on node ``i`` through a connection."""
    nodes: list[tuple[int, int]] = []
    index: dict[tuple[int, int], int] = {}
    for c, comp in enumerate(components):
        for k, name in enumerate(comp.out_names):
            if comp.depends.get(name):
                index[(c, k)] = len(nodes)
                nodes.append((c, k))
    succ: list[set[int]] = [set() for _ in nodes]
    for e, comp in enumerate(components):
        for name, link in zip(comp.in_names, comp.in_links, strict=True):
            src = index.get((link.src, link.src_slot))
            if src is None:  # a state output: up to date before the propagation
                continue
            for k, out in enumerate(comp.out_names):
                if name in comp.depends.get(out, ()):
                    succ[src].add(index[(e, k)])
    return nodes, succ


def strongly_connected(succ: list[set[int]]) -> list[list[int]]:
    """The strongly connected components of the graph ``succ``, each sorted, in
    topological order (a component before every one it feeds)."""
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    on: set[int] = set()
    stack: list[int] = []
    sccs: list[list[int]] = []

    def visit(v: int) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)

    for root in range(len(succ)):
        if root in index:
            continue
        visit(root)
        work = [(root, iter(sorted(succ[root])))]
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    visit(w)
                    work.append((w, iter(sorted(succ[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:  # every successor of v seen: v is done
                work.pop()
                if work:
                    u = work[-1][0]
                    low[u] = min(low[u], low[v])
                if low[v] == index[v]:
                    grp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        grp.append(w)
                        if w == v:
                            break
                    sccs.append(sorted(grp))
    sccs.reverse()  # Tarjan yields reverse topological order
    return sccs


def loop_entry_order(grp: list[int], components) -> list[int]:
    """The members of the loop ``grp`` in the order a Gauss-Seidel sweep evaluates them.

    The first member is evaluated from the other members' values of the last instant (or
    trial point); the later ones each from values of this sweep. So the sweep starts at
    the member (1) with the smallest share of inputs from the loop that are feed-through
    outputs in the current mode (a state output, such as an engine's spool speed after a
    step, is already up to date before the loop); then (2) whose own outputs into the
    loop are the smallest share of feed-through, by the step-mode dependencies (the less
    they depend on its inputs, the closer its first evaluation is to the answer); then by
    index. The CTAT's engine / bleed-penalty loop at initialization (a trim): the engine
    first (both have every loop input stale; the engine's spool is a state, 2 of its 4
    loop outputs feed-through, the bleed penalty's 6 of 6): one evaluation of the bleed
    penalty fewer per propagation than the other order (bench/bench_instructions.py)."""
    members = set(grp)
    feeds: dict[int, set[int]] = {m: set() for m in grp}  # member -> its slots into the loop
    for m in grp:
        for link in components[m].in_links:
            if link.src in members and link.src != m:
                feeds[link.src].add(link.src_slot)

    def stale_inputs(m: int) -> float:
        links = [k for k in components[m].in_links if k.src in members and k.src != m]
        stale = 0
        for k in links:
            src = components[k.src]
            stale += bool(src.depends.get(src.out_names[k.src_slot]))
        return stale / len(links) if links else 1.0

    def feedthrough_outputs(m: int) -> float:
        comp = components[m]
        deps = comp.depends_by_mode["step"]
        slots = feeds[m]
        ft = sum(1 for k in slots if deps.get(comp.out_names[k]))
        return ft / len(slots) if slots else 1.0

    return sorted(grp, key=lambda m: (stale_inputs(m), feedthrough_outputs(m), m))


def _is_cycle(grp: list[int], succ: list[set[int]]) -> bool:
    return len(grp) > 1 or grp[0] in succ[grp[0]]


class _Merged:
    """Node sets merged by union-find (loops that share a component become one)."""

    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, nodes) -> bool:
        roots = sorted({self.find(i) for i in nodes})
        for r in roots[1:]:
            self.parent[r] = roots[0]
        return len(roots) > 1


def _units(nodes, succ) -> tuple[list[list[int]], list[bool], list[set[int]]]:
    """The variable graph's strongly connected components in topological order, loops
    that share a component merged (and whatever then lies on a cycle through them, until
    none does): (the units as node lists, whether each is a loop, each unit's successor
    units)."""
    merged = _Merged(len(nodes))
    while True:
        roots = sorted({merged.find(i) for i in range(len(nodes))})
        at = {r: q for q, r in enumerate(roots)}
        members: list[list[int]] = [[] for _ in roots]
        for i in range(len(nodes)):
            members[at[merged.find(i)]].append(i)
        qsucc: list[set[int]] = [set() for _ in roots]
        for i, out in enumerate(succ):
            qsucc[at[merged.find(i)]].update(at[merged.find(j)] for j in out)
        sccs = strongly_connected(qsucc)
        changed = False
        by_comp: dict[int, list[int]] = {}
        for g in sccs:
            if _is_cycle(g, qsucc):
                changed |= merged.union(i for q in g for i in members[q])
                for i in (i for q in g for i in members[q]):
                    by_comp.setdefault(nodes[i][0], []).append(i)
        for same in by_comp.values():
            changed |= merged.union(same)
        if not changed:  # every component of the quotient graph is one node of it
            pos = {g[0]: p for p, g in enumerate(sccs)}
            units = [members[g[0]] for g in sccs]
            loops = [g[0] in qsucc[g[0]] for g in sccs]
            after = [{pos[b] for b in qsucc[g[0]] if b != g[0]} for g in sccs]
            return units, loops, after


def _schedule(components, nodes, units, loops, after) -> tuple[list, list[list[int]]]:
    """(the steps, the loop steps among them) that read every unit after the units it
    depends on (module docstring), visiting each component as few times as this greedy
    choice gives: a component whose every unit left is ready, else a loop that is ready,
    else the component of the first ready unit; a loop also completes the ready units of
    its members. Then a :class:`WriteOnly` step for every component whose last inputs are
    read after its last visit."""
    preds: list[set[int]] = [set() for _ in units]
    for u, out in enumerate(after):
        for v in out:
            preds[v].add(u)
    comp = [nodes[unit[0]][0] for unit in units]  # (a unit that is no loop is one node)
    left: dict[int, set[int]] = {}
    for u in range(len(units)):
        if not loops[u]:
            left.setdefault(comp[u], set()).add(u)
    done_at: dict[int, int] = {}
    steps: list[list[int]] = []
    loop_steps: list[list[int]] = []

    def ready() -> list[int]:
        return [u for u in range(len(units)) if u not in done_at and preds[u] <= done_at.keys()]

    def finish(us, p: int) -> None:
        for u in us:
            done_at[u] = p
            if not loops[u]:
                left[comp[u]].discard(u)

    while len(done_at) < len(units):
        rd = ready()
        by_comp: dict[int, list[int]] = {}
        for u in rd:
            if not loops[u]:
                by_comp.setdefault(comp[u], []).append(u)
        whole = [c for c, us in by_comp.items() if len(us) == len(left[c])]
        loop = next((u for u in rd if loops[u]), None)
        p = len(steps)
        if whole or loop is None:
            c = whole[0] if whole else comp[rd[0]]
            steps.append([c])
            finish(by_comp[c], p)
            continue
        members = sorted({nodes[i][0] for i in units[loop]})
        steps.append(loop_entry_order(members, components))
        loop_steps.append(steps[-1])
        finish([loop], p)
        while True:  # the members' other units now ready were read in the loop's sweeps
            more = [u for u in ready() if not loops[u] and comp[u] in members]
            if not more:
                break
            finish(more, p)
    unit_of = {i: u for u, unit in enumerate(units) for i in unit}
    final = {node: done_at[unit_of[i]] for i, node in enumerate(nodes)}
    return steps + _write_steps(components, final, steps, loop_steps), loop_steps


def _write_steps(components, final: dict, steps: list, loop_steps: list) -> list[WriteOnly]:
    """A :class:`WriteOnly` step for every component with connected inputs that no step
    visits, or whose last visit comes before a source of its inputs is final (``final``:
    feed-through output -> the step that reads it last; a loop's members read their
    inputs final in its last sweep)."""
    last: dict[int, int] = {}
    for p, step in enumerate(steps):
        for c in step:
            last[c] = p
    looped = {id(s) for s in loop_steps}
    out = []
    for c, comp in enumerate(components):
        if not comp.in_links:
            continue
        if c not in last:
            out.append(WriteOnly.of(c, None))
            continue
        late = []
        for j, link in enumerate(comp.in_links):
            p = final.get((link.src, link.src_slot))
            if p is not None and not (last[c] > p or (last[c] == p and id(steps[p]) in looped)):
                late.append(j)
        if late:
            out.append(WriteOnly.of(c, tuple(late)))
    return out


def propagation_order(components, by: str = "variable") -> tuple[list, list[list[int]]]:
    """(the steps of a propagation, the loops among them; each loop's members in
    ``loop_entry_order``), from the graph ``by`` variable or by component (module
    docstring), in the components' current mode."""
    if by not in GRAPHS:
        raise ValueError(f"graph {by!r}: choose one of {GRAPHS}")
    if by == "component":
        succ = feedthrough_successors(components)
        groups = strongly_connected(succ)
        for i, g in enumerate(groups):
            if len(g) > 1:
                groups[i] = loop_entry_order(g, components)
        return groups, [g for g in groups if _is_cycle(g, succ)]
    nodes, succ = variable_successors(components)
    units, loops, after = _units(nodes, succ)
    return _schedule(components, nodes, units, loops, after)


def mode_orders(components, by: str = "variable") -> dict[str, tuple]:
    """Mode ("init", "step") -> :func:`propagation_order` of ``components`` in it (left
    in step mode): what loading gives a system (``CoSimSystem._orders``)."""
    orders = {}
    for mode in ("init", "step"):
        for comp in components:
            comp.use(mode)
        orders[mode] = propagation_order(components, by=by)
    for comp in components:
        comp.use("step")
    return orders
