"""Grid inference: our method against the thesis method on simulated tray scans.

Every scenario is rendered once (`pickgrid.sim.tray`); for each seed protocol the same clicks (with
2 px click noise) go to both methods. A suggestion is correct when it lies within 2 cm (3D) of a true
top-face centre, one suggestion per product (Hungarian assignment). Recall = correct / products,
precision = correct / suggestions, F1 their harmonic mean; errors are over the correct matches.
Rows average over `--trials` click draws. A last row times a 1280x720 scan with 10 seeds.

    .venv/bin/python benchmarks/grid.py            # about a minute on one core
    .venv/bin/python benchmarks/grid.py --trials 1 --latency-runs 10
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from pickgrid.grid import GridError, suggest_grid
from pickgrid.sim.tray import TraySpec, click_seeds, render_tray_scan

TOLERANCE = 0.02  # metres
PROTOCOLS = ("corners", "neighbours_far", "row", "random")
METHODS = ("thesis", "ours")

SCENARIOS: dict[str, TraySpec] = {
    "cans 3x4 (thesis study)": TraySpec(),
    "soap bars 58x135 4x3": TraySpec(
        shape="box", width=0.058, length=0.135, height=0.03, rows=4, cols=3
    ),
    "cans with gaps 3x4": TraySpec(pitch=(0.095, 0.09), camera_height=0.8),
    "hex cans 5x6, yaw 0.3": TraySpec(packing="hex", rows=5, cols=6, yaw=0.3),
    "oblique 4x5, shear 0.3": TraySpec(
        packing="oblique", shear=0.3, rows=4, cols=5, pitch=(0.07, 0.07)
    ),
    "poor depth: 30% holes, tilt 0.2": TraySpec(hole_fraction=0.3, camera_tilt=0.2),
    "pallet 7x9 boxes": TraySpec(
        shape="box", width=0.06, length=0.08, height=0.05, rows=7, cols=9, camera_height=1.0
    ),
    "jitter 3 mm, yaw noise, 1 missing": TraySpec(
        jitter=0.003, yaw_jitter=0.3, missing=((1, 2),), rows=4, cols=5
    ),
    "plain boxes, tight 3x4": TraySpec(
        shape="box", texture="plain", width=0.08, length=0.12, height=0.06
    ),
    "small 2x2, distortion": TraySpec(rows=2, cols=2, distortion=(-0.08, 0.02, 0.0, 0.0)),
}


@dataclass
class Tally:
    recall: list[float] = field(default_factory=list)
    precision: list[float] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    latency: list[float] = field(default_factory=list)

    def add(self, truth: np.ndarray, positions: np.ndarray, seconds: float) -> None:
        self.latency.append(seconds)
        if len(positions) == 0:
            self.recall.append(0.0)
            self.precision.append(0.0)
            return
        d = np.linalg.norm(positions[:, None] - truth[None], axis=2)
        rows, cols = linear_sum_assignment(d)
        good = d[rows, cols] < TOLERANCE
        self.recall.append(good.sum() / len(truth))
        self.precision.append(good.sum() / len(positions))
        self.errors.extend((d[rows, cols][good] * 1000).tolist())

    @property
    def f1(self) -> float:
        r, p = np.mean(self.recall), np.mean(self.precision)
        return 0.0 if r + p == 0 else float(2 * r * p / (r + p))

    def cells(self) -> list[str]:
        med = f"{np.median(self.errors):.1f}" if self.errors else "-"
        mx = f"{np.max(self.errors):.1f}" if self.errors else "-"
        return [
            f"{np.mean(self.recall):.2f}",
            f"{np.mean(self.precision):.2f}",
            f"{self.f1:.2f}",
            med,
            mx,
            f"{1000 * np.median(self.latency):.0f}",
        ]


def run_method(scan, seeds, size, method: str) -> tuple[np.ndarray, float]:
    depth = scan.depth_m
    start = time.perf_counter()
    try:
        result = suggest_grid(scan.rgb, depth, scan.camera, seeds, size, method=method)
        positions = np.array([s["position"] for s in result.suggestions]).reshape(-1, 3)
    except GridError as exc:  # a method failing on valid input scores nothing on that trial
        print(f"  {method} raised: {exc}", file=sys.stderr)
        positions = np.zeros((0, 3))
    return positions, time.perf_counter() - start


def object_size(spec: TraySpec) -> tuple[float, float, float]:
    return (spec.width, spec.length if spec.shape == "box" else spec.width, spec.height)


def benchmark(trials: int) -> tuple[list[list[str]], dict[str, list[float]]]:
    rows, f1s = [], {m: [] for m in METHODS}
    for name, spec in SCENARIOS.items():
        scan = render_tray_scan(spec)
        truth = np.array([p.centre_world for p in scan.products])
        for protocol in PROTOCOLS:
            tallies = {m: Tally() for m in METHODS}
            for trial in range(trials):
                seeds = click_seeds(scan, protocol, 5, np.random.default_rng(1000 * trial + 7))
                for method in METHODS:
                    positions, seconds = run_method(scan, seeds, object_size(spec), method)
                    tallies[method].add(truth, positions, seconds)
            for m in METHODS:
                f1s[m].append(tallies[m].f1)
            rows.append([name, protocol, *tallies["thesis"].cells(), *tallies["ours"].cells()])
    return rows, f1s


def latency(runs: int) -> dict[str, tuple[float, float]]:
    """Median and 90th percentile (ms) of one suggestion on a 1280x720 scan with 10 seeds."""
    spec = TraySpec(rows=4, cols=5, width_px=1280, height_px=720)
    scan = render_tray_scan(spec)
    seeds = click_seeds(scan, "random", 10, np.random.default_rng(3))
    assert len(seeds) == 10
    out = {}
    for method in METHODS:
        run_method(scan, seeds, object_size(spec), method)  # warm-up (imports, caches)
        times = [run_method(scan, seeds, object_size(spec), method)[1] * 1000 for _ in range(runs)]
        out[method] = (float(np.median(times)), float(np.percentile(times, 90)))
    return out


def markdown(rows, f1s, lat) -> str:
    head = ["scenario", "seeds"] + [
        f"{m} {c}" for m in METHODS for c in ("R", "P", "F1", "med mm", "max mm", "ms")
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    mean = {m: float(np.mean(f1s[m])) for m in METHODS}
    wins = sum(o >= t - 1e-9 for o, t in zip(f1s["ours"], f1s["thesis"], strict=True))
    lines.append("")
    lines.append(
        f"Mean F1: ours {mean['ours']:.3f}, thesis {mean['thesis']:.3f}; "
        f"ours >= thesis on {wins} of {len(rows)} rows."
    )
    lines.append(
        "Latency, 1280x720 scan, 10 seeds: "
        + ", ".join(f"{m} median {lat[m][0]:.1f} ms (p90 {lat[m][1]:.1f} ms)" for m in METHODS)
        + "."
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=3, help="click draws per row (default 3)")
    parser.add_argument(
        "--latency-runs", type=int, default=30, help="timed runs for the latency row"
    )
    args = parser.parse_args()
    start = time.perf_counter()
    rows, f1s = benchmark(args.trials)
    lat = latency(args.latency_runs)
    print(markdown(rows, f1s, lat))
    print(f"\n({time.perf_counter() - start:.0f} s, {args.trials} trials per row)")


if __name__ == "__main__":
    main()
