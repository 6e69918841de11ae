"""Wall time of the default tune, and its ratio to pygad's own overhead measured in the same run.

    .venv/bin/python bench/tune.py [--repeat 3] [--robot irb2000] [--sigma-range 0 0.07]

The default tune is ``gdls-tune``'s: gdls on the IRB 2000, static objective (eq. 10–12), population 300, 16
bits per parameter, seed 1. pygad's overhead is the same GA (same settings, same number of generations)
with a zero-cost batched fitness — everything but the objective. Two such fitnesses:

- ``constant``: every solution scores 1. Then no solution is below average, so adaptive mutation uses only
  its low rate and pygad does less mutation work than in a real run: a flattering baseline.
- ``sphere``: 1/(1 + ‖x − c‖²) of the decoded parameters (µs per call). pygad then selects, converges and
  mutates as in a real run. This is the baseline of the ratio.

Goals: ratio ≤ 1.5, default tune < 5 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gdls_ik.tuning import TuneResult, tune
from gdls_ik.tuning.ga import build_ga, decode
from gdls_ik.tuning.settings import searched_parameters


def pygad_overhead(result: TuneResult, kind: str) -> float:
    """Seconds the tuner's GA (:func:`build_ga`, ``result``'s settings and generations) takes when the fitness costs
    nothing (``constant`` or ``sphere``)."""
    s = result.settings
    unit = np.array([[0.0, 1.0]] * len(searched_parameters(s.method)))

    def free(ga: object, solutions: np.ndarray, indices: object) -> np.ndarray:
        if kind == "constant":
            return np.ones(len(solutions))
        x = decode(np.asarray(solutions), unit, s.bits, s.coding)  # the tuner's decoding, onto [0, 1]
        return 1.0 / (1.0 + np.square(x - 0.3).sum(axis=1))

    ga = build_ga(s, len(unit) * s.bits, free, generations=result.generations)
    start = time.perf_counter()
    ga.run()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--robot", default="irb2000")
    parser.add_argument("--sigma-range", nargs="+", default=None, help="LOW HIGH or auto (default: the tuner's)")
    args = parser.parse_args()
    options = {}
    if args.sigma_range:
        options["sigma_range"] = "auto" if args.sigma_range == ["auto"] else tuple(float(v) for v in args.sigma_range)
    tunes, overheads, rows = [], [], []
    for _ in range(args.repeat):
        start = time.perf_counter()
        result = tune(args.robot, **options)
        wall = time.perf_counter() - start  # includes loading the robot and building the objective
        constant = pygad_overhead(result, "constant")
        overhead = pygad_overhead(result, "sphere")
        tunes.append(wall)
        overheads.append(overhead)
        rows.append((wall, constant, overhead, wall / overhead, result.generations, result.evaluations))
    s = result.settings
    print(f"default tune: {result.robot} {result.method}, {s.objective}, σ in {list(s.sigma_range)}, population {s.population}")
    print(f"  result: {result.parameters}, objective {result.objective:.6g}, margin {result.constraint_margin:.2g}")
    print("| run | tune s | pygad, constant fitness s | pygad, sphere fitness s | ratio tune/sphere | generations | scored |")
    print("|---|---|---|---|---|---|---|")
    for i, (wall, constant, overhead, ratio, generations, evaluations) in enumerate(rows, 1):
        print(f"| {i} | {wall:.2f} | {constant:.2f} | {overhead:.2f} | {ratio:.2f} | {generations} | {evaluations} |")
    ratio = statistics.median(t / o for t, o in zip(tunes, overheads, strict=True))
    wall = statistics.median(tunes)
    print(f"median: tune {wall:.2f} s (goal < 5 s), ratio {ratio:.2f} (goal ≤ 1.5)")


if __name__ == "__main__":
    main()
