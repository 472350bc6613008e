"""Speed of the high-fidelity plants: construction, one step, and the closed loop's readouts.

    .venv/bin/python benchmarks/plant.py

The closed loop calls ``step`` and the readouts (``modal_coordinates``, ``point_value``,
``l2_norm``, ``profile``) once per sample, 250+ times per simulation. A finite-element
step is one dense (n_nodes × n_nodes) mat-vec, so it is memory- and BLAS-bound; on a
busy machine OpenBLAS threads can slow such small products down several-fold, and
``OPENBLAS_NUM_THREADS=1`` is then faster.
"""

from __future__ import annotations

import time

import numpy as np

from workbench.modal import ReactionDiffusion
from workbench.plant import FiniteElementPlant, ModalPlant


def best_of(fn, repeat: int = 5, number: int = 200) -> float:
    """Best mean time of ``fn()`` in seconds over ``repeat`` batches of ``number`` calls."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main() -> None:
    pde = ReactionDiffusion(0.15, 1.6631)
    z = np.linspace(0.0, 1.0, 101)
    print(f"{'plant':<32} {'build':>9} {'step':>9} {'readouts':>9} {'250 steps':>10}")
    cases = [
        (f"FE {n} nodes ({integ})", lambda n=n, i=integ: FiniteElementPlant(pde, 0.016, n, i))
        for n, integ in [(201, "eigh"), (401, "eigh"), (401, "expm"), (801, "eigh")]
    ]
    cases.append(("modal 200 modes", lambda: ModalPlant(pde, 0.016, 200)))
    for name, make in cases:
        t0 = time.perf_counter()
        plant = make()
        build = time.perf_counter() - t0
        s = plant.initial_state(lambda x: np.sin(np.pi * x))
        step = best_of(lambda plant=plant, s=s: plant.step(s, 1.0, 0.37))
        read = best_of(
            lambda plant=plant, s=s: (
                plant.modal_coordinates(s, 15),
                plant.point_value(s, 0.41),
                plant.l2_norm(s),
                plant.profile(s, z),
            )
        )
        print(
            f"{name:<32} {build * 1e3:>7.1f}ms {step * 1e6:>7.1f}us {read * 1e6:>7.1f}us "
            f"{250 * (step + read) * 1e3:>8.1f}ms"
        )


if __name__ == "__main__":
    main()
