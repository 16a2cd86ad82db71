"""Fixed-step integrators shared by the FMUs and the monolithic reference runs."""

from __future__ import annotations

from collections.abc import Callable, Sequence


def rk4_step(
    f: Callable[[list[float]], list[float]], x: Sequence[float], h: float, k1=None
) -> list[float]:
    """One classical 4th-order Runge-Kutta step of x' = f(x) over h (autonomous form);
    ``k1``: f(x) when the caller has it (the same step, one evaluation less)."""
    if k1 is None:
        k1 = f(x)
    k2 = f([a + 0.5 * h * b for a, b in zip(x, k1)])
    k3 = f([a + 0.5 * h * b for a, b in zip(x, k2)])
    k4 = f([a + h * b for a, b in zip(x, k3)])
    return [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
