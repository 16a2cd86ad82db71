"""The order in which the master propagates connected values: the direct feed-through
graph of the components and its strongly connected components.

An edge ``a -> b`` means a connected output of ``a`` that depends on ``a``'s inputs
(ModelStructure) feeds an input of ``b``: ``b`` must be read after ``a`` is set. The
strongly connected components, in topological order, are the propagation groups; a group
of more than one component (or one feeding itself) is an algebraic loop, iterated by the
master. Tarjan's algorithm (R. Tarjan, SIAM J. Comput. 1(2), 1972), iterative so that a
long chain does not hit Python's recursion limit.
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


def propagation_order(components) -> tuple[list[list[int]], list[list[int]]]:
    """(groups in propagation order, the groups that are algebraic loops)."""
    succ = feedthrough_successors(components)
    groups = strongly_connected(succ)
    loops = [g for g in groups if len(g) > 1 or g[0] in succ[g[0]]]
    return groups, loops
