"""The loops compute the same thing: their final states are compared.

Master and naive fmpy loop make the same floating-point operations in the
same order: they must agree bit for bit. libcosim computes the communication
points as integer nanoseconds / 1e9 where the master computes n * h, which
can differ in the last bit; so it is compared with a tolerance, as is ecos,
which adds up its time. The native kernel must equal the Python master exactly."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .scenario import STATE, Timing

LIBCOSIM_ATOL = 1e-9  # m (or rad, rad/s)
ECOS_ATOL = 1e-9  # ecos adds up its time: the wind change is reached within a relative 1e-9


@dataclass
class Check:
    what: str
    ok: bool
    worst: float
    tolerance: float

    def line(self) -> str:
        kind = "exact" if self.tolerance == 0 else f"|diff| <= {self.tolerance:g}"
        return f"{'PASS' if self.ok else 'FAIL'}  {self.what}: max |diff| = {self.worst:.3g} ({kind})"


def compare(a: Timing, b: Timing, tolerance: float, names=("plant.x", "plant.y")) -> Check:
    diffs = [abs(a.state[n] - b.state[n]) for n in names]
    worst = max(diffs)
    ok = all(math.isfinite(a.state[n]) and math.isfinite(b.state[n]) for n in names) and worst <= tolerance
    return Check(f"{a.name} vs {b.name} on {', '.join(names)}", ok, worst, tolerance)


def checks(results: dict[str, Timing]) -> list[Check]:
    """Gauss-Seidel master against the naive loop (exact), Jacobi master against libcosim."""
    out = [compare(results["master-gauss-seidel"], results["naive-fmpy"], 0.0, STATE)]
    for alg in ("gauss-seidel", "jacobi"):
        if f"native-{alg}" in results:
            out.append(compare(results[f"master-{alg}"], results[f"native-{alg}"], 0.0, STATE))
    for name in ("libcosim+observer", "libcosim+observer-pinned"):
        if name in results:
            out.append(compare(results["master-jacobi"], results[name], LIBCOSIM_ATOL))
    for name in ("ecos", "ecos-pinned"):
        if name in results:
            out.append(compare(results["master-jacobi"], results[name], ECOS_ATOL))
    return out
