#!/usr/bin/env python3
"""The most a parallel SST can gain at equal *time*, given the serial cost curve.

Per scene, fits T(N) = a·N + b·N²/2 (iteration N costs a + b·N: BestNear reads a share of the active
set, which grows with the tree) to `scene iterations seconds` lines, then answers: a run k times
faster on the same tree does in time t the iterations the serial run does in k·t; how many
more is that than serial does in t?

usage: equal_time_ceiling.py results/bench_planners/serial_cost_curve.txt
"""
import math
import sys


def fit(points):
    """Least squares for T = a·N + b·N²/2 (no intercept: zero iterations take no time)."""
    s11 = sum(n * n for n, _ in points)
    s12 = sum(n ** 3 / 2 for n, _ in points)
    s22 = sum((n * n / 2) ** 2 for n, _ in points)
    t1 = sum(n * t for n, t in points)
    t2 = sum(n * n / 2 * t for n, t in points)
    det = s11 * s22 - s12 * s12
    return (t1 * s22 - t2 * s12) / det, (s11 * t2 - s12 * t1) / det


def iterations_in(a, b, t):
    return (-a + math.sqrt(a * a + 2 * b * t)) / b


def report(scene, points):
    a, b = fit(points)
    print(f"{scene}: iteration N costs {a * 1e6:.2f} µs + {b * 1e12:.1f} ps × N "
          f"({(a + b * 1e6) * 1e6:.1f} µs at N = 10⁶)")
    for n, t in points:
        print(f"  {int(n):>8} iterations: measured {t:6.2f} s, fit {a * n + b * n * n / 2:6.2f} s")
    if b <= 0:
        print("  no growth: equal-time gains equal equal-work gains")
        return
    print("  equal-time gain of a run k× faster at equal work:")
    for t in (10, 20):
        serial = iterations_in(a, b, t)
        gains = ", ".join(f"k = {k}: {iterations_in(a, b, k * t) / serial:.2f}×" for k in (1.8, 1.9, 2.0))
        print(f"    {t} s runs (serial {serial:,.0f} iterations): {gains}")
    for t in (10, 20):
        # How much smaller the growth per iteration b must be for 1.7× at k = 1.9.
        f = 1.0
        while iterations_in(a, b / f, 1.9 * t) / iterations_in(a, b / f, t) < 1.7:
            f *= 1.05
        print(f"    for 1.7× in {t} s runs at k = 1.9, b must shrink {f:.0f}×")


def main(path):
    scenes = {}
    with open(path) as f:
        for line in f:
            if line.strip() and not line.startswith("#"):
                scene, n, t = line.split()
                scenes.setdefault(scene, []).append((float(n), float(t)))
    for scene, points in scenes.items():
        report(scene, points)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/bench_planners/serial_cost_curve.txt")
