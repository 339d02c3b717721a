"""Controller.step call cost from Python (issue 19's benchmark; not a test).

    .venv/python/bin/python python/bench_step.py

Times 200,000 steps of the 747's pitch-rate controller (specs/b747.spec, adaptation on) through
the `hac.Controller` wrapper (lists in, numpy out) and through the native object with
preallocated numpy arrays, and prints microseconds per call. The Rust step alone is
`cargo bench -p hac-macros --bench step` (runtime rows).
"""

import pathlib
import time

import numpy as np

import hac

ROOT = pathlib.Path(__file__).resolve().parents[1]
N = 200_000

design = hac.synth(str(ROOT / "specs" / "b747.spec"))
c = design.controller("longitudinal")
c.outer_loop = False
c.adaptation = True
y, z, g, cmd = (np.array([v]) for v in (0.01, 0.01, 1.0, 0.02))


def per_call(f):
    for _ in range(1000):
        f()
    best = float("inf")
    for _ in range(3):
        c.reset()
        t0 = time.perf_counter()
        for _ in range(N):
            f()
        best = min(best, (time.perf_counter() - t0) / N)
    return best * 1e6


raw = c._raw
print(f"hac.Controller.step (wrapper, lists):      {per_call(lambda: c.step([0.01], [0.01], [1.0], [0.02])):.2f} us")
print(f"hac.Controller.step (wrapper, arrays):     {per_call(lambda: c.step(y, z, g, cmd)):.2f} us")
print(f"native step (preallocated float64 arrays): {per_call(lambda: raw.step(y, z, g, cmd)):.2f} us")
