"""The system's feedthrough graph: connections (output -> input) and direct feedthroughs
(input -> output of one FMU). Its strongly connected components with more than one node are
the algebraic loops; the Gauss-Seidel stepping order is derived from the connections."""
from __future__ import annotations

from typing import Dict, List, Mapping, Optional, Sequence

from .errors import ConfigError


def feedthrough_graph(cs) -> Dict[str, List[str]]:
    """Edges 'inst.var' -> 'inst.var': connections (output -> input) and direct
    feedthroughs (input -> output of the same instance)."""
    edges: Dict[str, List[str]] = {}
    for con in cs.spec.connections:
        edges.setdefault(f"{con.start_element}.{con.start_connector}", []).append(
            f"{con.end_element}.{con.end_connector}")
    for inst, m in cs.models.items():
        for out, ins in m.feedthrough.items():
            for i in sorted(ins):
                edges.setdefault(f"{inst}.{i}", []).append(f"{inst}.{out}")
    return edges


def strongly_connected(edges: Mapping[str, Sequence[str]]) -> List[List[str]]:
    """Tarjan's algorithm (iterative): the strongly connected components of a graph, each in
    discovery order, in the order they complete (a component before those that feed it)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    on: set = set()
    stack: List[str] = []
    out: List[List[str]] = []
    counter = 0
    nodes = list(edges) + [n for vs in edges.values() for n in vs if n not in edges]
    for root in dict.fromkeys(nodes):
        if root in index:
            continue
        work = [(root, iter(edges.get(root, ())))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(edges.get(nxt, ()))))
                elif nxt in on:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == node:
                        break
                out.append(sorted(comp, key=index.__getitem__))
    return out


def algebraic_loops(cs) -> List[List[str]]:
    """The system's algebraic loops: the strongly connected components of the feedthrough
    graph with more than one node (or a node feeding itself), as lists of 'inst.var'."""
    edges = feedthrough_graph(cs)
    return [c for c in strongly_connected(edges)
            if len(c) > 1 or c[0] in edges.get(c[0], ())]


def _cycle(cs, loop: List[str]) -> List[str]:
    """One cycle through a loop, closed (first node repeated), for messages: from the loop's
    first node in the graph's order (a connection's output), depth first back to it."""
    edges = feedthrough_graph(cs)
    members = set(loop)
    start = next(n for n in list(edges) + loop if n in members)

    def dfs(path):
        for nxt in edges.get(path[-1], ()):
            if nxt == start:
                return path + [start]
            if nxt in members and nxt not in path:
                r = dfs(path + [nxt])
                if r:
                    return r
        return None
    return dfs([start]) or loop + loop[:1]


def _algebraic_loop(cs) -> Optional[List[str]]:
    """The first algebraic loop as a closed cycle, or None (kept for callers of old)."""
    loops = algebraic_loops(cs)
    return _cycle(cs, loops[0]) if loops else None


def stepping_order(cs, explicit: Optional[Sequence[str]] = None) -> List[str]:
    """Gauss-Seidel order: upstream first; in a loop, FMUs without direct feedthrough first."""
    names = [c.name for c in cs.spec.components]
    if explicit:
        if sorted(explicit) != sorted(names):
            raise ConfigError([f"order {', '.join(explicit)!s} must name every component exactly once "
                               f"({', '.join(names)})"])
        return list(explicit)
    deps = {n: set() for n in names}
    for con in cs.spec.connections:
        if con.start_element != con.end_element:
            deps[con.end_element].add(con.start_element)
    feed = {n: any(cs.models[n].feedthrough.values()) for n in names}
    # each time: the first component (in the file's order) whose sources are all placed; in a
    # loop, the first without direct feedthrough, else the first left. Kept linear in the
    # components and connections (a heap of the ready ones), so that thousands of instances
    # start without a quadratic pause.
    import heapq
    index = {n: i for i, n in enumerate(names)}
    users: Dict[str, List[str]] = {n: [] for n in names}
    for n, ds in deps.items():
        for d in ds:
            users[d].append(n)
    waiting = {n: len(deps[n]) for n in names}
    ready = [index[n] for n in names if not waiting[n]]
    heapq.heapify(ready)
    placed = [False] * len(names)
    order: List[str] = []
    first = 0                       # every component before it is placed
    while len(order) < len(names):
        while ready and placed[ready[0]]:
            heapq.heappop(ready)
        if ready:
            i = heapq.heappop(ready)
        else:
            while placed[first]:
                first += 1
            left = (j for j in range(first, len(names)) if not placed[j])
            i = next((j for j in left if not feed[names[j]]), first)
        placed[i] = True
        n = names[i]
        order.append(n)
        for u in users[n]:
            waiting[u] -= 1
            if waiting[u] == 0 and not placed[index[u]]:
                heapq.heappush(ready, index[u])
    return order
