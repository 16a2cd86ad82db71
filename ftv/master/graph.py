"""The order in which the master propagates connected values: the direct feed-through
graph of the components and its strongly connected components.

An edge ``a -> b`` means a connected output of ``a`` that depends on ``a``'s inputs
(ModelStructure) feeds an input of ``b``: ``b`` must be read after ``a`` is set. The
strongly connected components, in topological order, are the propagation groups; a group
of more than one component (or one feeding itself) is an algebraic loop, iterated by the
master (Gauss-Seidel, ``CoSimSystem._solve_loop``), entered at the member whose outputs
into the loop depend least on their inputs (``loop_entry_order``). Tarjan's algorithm
(R. Tarjan, SIAM J. Comput. 1(2), 1972), iterative so that a long chain does not hit
Python's recursion limit.
"""

from __future__ import annotations


def feedthrough_successors(components) -> list[set[int]]:
    """``succ[a]``: the components that read a feed-through output of component ``a``."""
    succ: list[set[int]] = [set() for _ in components]
    for e, comp in enumerate(components):
        for link in comp.in_links:
            src = components[link.src]
            if src.depends.get(src.out_names[link.src_slot]):  # changes with its inputs
                succ[link.src].add(e)
    return succ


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
    index. The CTAT's engine / bleed-penalty loop: after a step the bleed penalty first
    (its spool input is the engine's state: 2 of its 4 loop inputs stale, the engine's 6
    of 6); at initialization (a trim) the engine first (both have every loop input
    stale; the engine's spool is a state, 2 of its 4 loop outputs feed-through, the bleed
    penalty's 6 of 6). Each is one evaluation of the other member fewer per propagation
    than the other order (bench/bench_instructions.py)."""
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


def propagation_order(components) -> tuple[list[list[int]], list[list[int]]]:
    """(groups in propagation order, the groups that are algebraic loops; each loop's
    members in ``loop_entry_order``)."""
    succ = feedthrough_successors(components)
    groups = strongly_connected(succ)
    for i, g in enumerate(groups):
        if len(g) > 1:
            groups[i] = loop_entry_order(g, components)
    loops = [g for g in groups if len(g) > 1 or g[0] in succ[g[0]]]
    return groups, loops
