#!/usr/bin/env python3
"""Summarise the criterion results of the pentagrid benches: ns per particle (median) and the
ratios to brute force and to the bare Euler step, per scene, and the scaling series.

    cargo bench -p pentagrid-benches
    python3 benches/summary.py [CRITERION_DIR...]

CRITERION_DIR defaults to $CARGO_TARGET_DIR/criterion, else target/criterion. Given copies
of several runs' directories, each benchmark's figure is the median of its runs' medians
(a steadier figure on a shared, noisy machine).
"""

import json
import os
import sys
from pathlib import Path


def load(root: Path):
    """{full_id: (median ns per iteration, elements per iteration)} of the latest runs."""
    results = {}
    for bench in root.rglob("new/benchmark.json"):
        meta = json.loads(bench.read_text())
        est = json.loads((bench.parent / "estimates.json").read_text())
        elements = (meta.get("throughput") or {}).get("Elements")
        if elements:
            results[meta["full_id"]] = (est["median"]["point_estimate"], elements)
    return results


def per_particle(results, full_id):
    ns, n = results[full_id]
    return ns / n


def scene(results, name):
    ids = sorted(k for k in results if k.startswith(name + "/"))
    if not ids:
        return
    brute = f"{name}/brute_force"
    floor = f"{name}/floor"
    print(f"\n{name} ({results[ids[0]][1]:,} particles), median ns per particle")
    print(f"  {'bench':<36} {'ns/particle':>11} {'vs brute':>9} {'vs floor':>9}")
    for k in ids:
        v = per_particle(results, k)
        vb = f"{v / per_particle(results, brute):.3f}" if brute in results else "-"
        vf = f"{v / per_particle(results, floor):.2f}" if floor in results else "-"
        print(f"  {k[len(name) + 1:]:<36} {v:>11.2f} {vb:>9} {vf:>9}")
    if brute in results and floor in results:
        acc = [k for k in ids if "/accelerated" in k]
        best = min(acc, key=lambda k: per_particle(results, k)) if acc else None
        if best:
            b = per_particle(results, brute) / per_particle(results, best)
            f = per_particle(results, best) / per_particle(results, floor)
            print(f"  best accelerated: {best[len(name) + 1:]}: {b:.2f}x faster than brute force,"
                  f" {f:.2f}x the floor")


def series(results, group, label):
    """Per function of `group` (ids `group/function/x`), ns per particle against x."""
    by_function = {}
    for k, (ns, n) in results.items():
        if k.startswith(group + "/"):
            _, function, x = k.split("/")
            by_function.setdefault(function, []).append((int(x), ns, n))
    if not by_function:
        return
    floor = {x: ns / n for x, ns, n in by_function.get("floor", [])}
    for function, pts in sorted(by_function.items()):
        pts.sort()
        print(f"\n{group}/{function}: median ns per particle by {label}")
        for x, ns, n in pts:
            vf = f"  {ns / n / floor[x]:.2f}x the floor" if x in floor and function != "floor" else ""
            print(f"  {x:>9,} {ns / n:>9.2f}  ({ns / 1e6:.3f} ms per step){vf}")
        first, last = pts[0], pts[-1]
        growth = (last[1] / last[2]) / (first[1] / first[2])
        print(f"  per-particle time, {first[0]:,} -> {last[0]:,}: x{growth:.2f}")
        if label == "particles" and len(pts) > 1:
            # Least-squares line through (particles, ns per step): slope in ns per particle.
            xs = [p[2] for p in pts]
            ys = [p[1] for p in pts]
            mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
            sxx = sum((x - mx) ** 2 for x in xs)
            slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
            print(f"  least-squares slope of time vs particles: {slope:.2f} ns per particle,"
                  f" intercept {(my - slope * mx) / 1e3:.1f} us")


def median(values):
    v = sorted(values)
    mid = len(v) // 2
    return v[mid] if len(v) % 2 else 0.5 * (v[mid - 1] + v[mid])


def main():
    if len(sys.argv) > 1:
        roots = [Path(a) for a in sys.argv[1:]]
    else:
        roots = [Path(os.environ.get("CARGO_TARGET_DIR", "target")) / "criterion"]
    runs = [load(root) for root in roots]
    results = {}
    for k in set().union(*runs):
        found = [r[k] for r in runs if k in r]
        results[k] = (median([ns for ns, _ in found]), found[0][1])
    if not results:
        sys.exit(f"no criterion results under {', '.join(map(str, roots))}")
    print(f"{len(roots)} run(s): {', '.join(map(str, roots))}")
    for name in ("paper", "spheres64"):
        scene(results, name)
    series(results, "scaling_particles", "particles")
    series(results, "scaling_objects", "objects")


if __name__ == "__main__":
    main()
