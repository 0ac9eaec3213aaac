"""Gauss-Seidel order from the connection graph and the components' sampling.

Sampled components first: a sampled component (a controller that samples its
inputs at t and holds its command) must read its sources before they step;
its command then holds over [t, t+h) for the components after it, which is
exact for a zero-order-hold controller. A component is sampled when its system
says so (`sampled = true`, as the standard wiring says of its controller, so
that the order does not depend on how a swapped FMU declares its outputs), or,
where the system is silent, when its connected outputs are all declared
discrete-time. The
others follow in topological order of the connection graph (sources first),
a loop broken at its first component by name. (With linear extrapolation a
sampled component is given its sources' values at the middle of its step.)
The user may fix the order instead (master.order)."""

from __future__ import annotations

from .system import SystemSpec


def _on_a_loop(node: str, among: set[str], preds: dict[str, set[str]]) -> bool:
    """Whether node reaches itself through predecessors within `among`."""
    seen, todo = set(), [p for p in preds[node] if p in among]
    while todo:
        p = todo.pop()
        if p == node:
            return True
        if p not in seen:
            seen.add(p)
            todo += [q for q in preds[p] if q in among]
    return False


def _topological(names: list[str], preds: dict[str, set[str]]) -> list[str]:
    order: list[str] = []
    remaining = sorted(names)
    while remaining:
        left = set(remaining)
        ready = [n for n in remaining if not (preds[n] & left)]
        if not ready:  # a loop: break it at a component on a loop, not one merely downstream of it
            ready = [n for n in remaining if _on_a_loop(n, left, preds)]
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


def gauss_seidel_order(spec: SystemSpec, variability: dict[tuple[str, str], str]) -> list[str]:
    """variability maps (component, output) to its declared variability."""
    if spec.master.order:
        return list(spec.master.order)
    names = sorted(spec.components)
    preds: dict[str, set[str]] = {n: set() for n in names}
    outputs: dict[str, list[str]] = {n: [] for n in names}
    for c in spec.connections:
        if c.source.component != c.target.component:
            preds[c.target.component].add(c.source.component)
        outputs[c.source.component].append(variability[(c.source.component, c.source.variable)])
    declared = {n: spec.components[n].sampled for n in names}
    sampled = [n for n in names if declared[n] is True or
               (declared[n] is None and outputs[n] and all(v == "discrete" for v in outputs[n]))]
    rest = [n for n in names if n not in sampled]
    return _topological(sampled, preds) + _topological(rest, preds)
