"""Grid inference: our method against the thesis method on simulated tray scans.

Every scenario is rendered once (`pickgrid.sim.tray`); for each seed protocol the same clicks (with
click noise, 2 px unless the scenario says otherwise) go to both methods. A suggestion is correct when it lies within 2 cm (3D) of a true
top-face centre, one suggestion per product (Hungarian assignment). Recall = correct / products,
precision = correct / suggestions, F1 their harmonic mean; errors are over the correct matches.
Rows average over `--trials` click draws; the last column runs ours without the object size (it
is then measured on the scan). A last line times a 1280x720 scan with 10 seeds.

    .venv/bin/python benchmarks/grid.py            # about 30 s on one core
    .venv/bin/python benchmarks/grid.py --trials 1 --latency-runs 10
"""

from __future__ import annotations

import argparse
import os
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

HEX_SHORT_ROWS = tuple((i, 5) for i in range(1, 5, 2))  # shifted rows hold one product fewer

SCENARIOS: dict[str, tuple[TraySpec, float]] = {  # spec, click noise (pixels)
    "cans 3x4 (thesis study)": (TraySpec(), 2.0),
    "soap bars 58x135 4x3": (
        TraySpec(shape="box", width=0.058, length=0.135, height=0.03, rows=4, cols=3),
        2.0,
    ),
    "cans with gaps 3x4": (TraySpec(pitch=(0.095, 0.09), camera_height=0.8), 2.0),
    "hex cans 5x6, yaw 0.3": (TraySpec(packing="hex", rows=5, cols=6, yaw=0.3), 2.0),
    "hex cans 5x6, short odd rows": (
        TraySpec(packing="hex", rows=5, cols=6, missing=HEX_SHORT_ROWS),
        2.0,
    ),
    "oblique 4x5, shear 0.3": (
        TraySpec(packing="oblique", shear=0.3, rows=4, cols=5, pitch=(0.07, 0.07)),
        2.0,
    ),
    "poor depth: 30% holes, tilt 0.2": (TraySpec(hole_fraction=0.3, camera_tilt=0.2), 2.0),
    "worse depth: 40% holes, tilt 0.35": (
        TraySpec(hole_fraction=0.4, camera_tilt=0.35, rows=4, cols=5),
        2.0,
    ),
    "pallet 7x9 boxes": (
        TraySpec(
            shape="box", width=0.06, length=0.08, height=0.05, rows=7, cols=9, camera_height=1.0
        ),
        2.0,
    ),
    "pallet 7x9 hex cans, 10% holes": (
        TraySpec(packing="hex", rows=7, cols=9, camera_height=1.2, hole_fraction=0.1),
        2.0,
    ),
    "jitter 3 mm, yaw noise, 1 missing": (
        TraySpec(jitter=0.003, yaw_jitter=0.3, missing=((1, 2),), rows=4, cols=5),
        2.0,
    ),
    "jitter 6 mm, labels turned 1 rad": (
        TraySpec(jitter=0.006, yaw_jitter=1.0, rows=4, cols=5, pitch=(0.072, 0.072)),
        2.0,
    ),
    "5 of 20 missing": (
        TraySpec(rows=4, cols=5, missing=((0, 2), (1, 1), (2, 3), (3, 0), (3, 4))),
        2.0,
    ),
    "click noise 5 px, 4x5": (TraySpec(rows=4, cols=5), 5.0),
    "plain boxes, tight 3x4": (
        TraySpec(shape="box", texture="plain", width=0.08, length=0.12, height=0.06),
        2.0,
    ),
    "plain hex cans, 30% holes": (
        TraySpec(texture="plain", packing="hex", rows=4, cols=5, hole_fraction=0.3),
        2.0,
    ),
    "small 2x2, lens distortion": (
        TraySpec(rows=2, cols=2, distortion=(-0.08, 0.02, 0.0, 0.0)),
        2.0,
    ),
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
    rows: list[list[str]] = []
    f1s: dict[str, list[float]] = {}
    for name, (spec, noise_px) in SCENARIOS.items():
        scan = render_tray_scan(spec)
        truth = np.array([p.centre_world for p in scan.products])
        for protocol in PROTOCOLS:
            tallies = {m: Tally() for m in (*METHODS, "no size")}
            for trial in range(trials):
                rng = np.random.default_rng(1000 * trial + 7)
                seeds = click_seeds(scan, protocol, 5, rng, noise_px=noise_px)
                for method in METHODS:
                    positions, seconds = run_method(scan, seeds, object_size(spec), method)
                    tallies[method].add(truth, positions, seconds)
                positions, seconds = run_method(
                    scan, seeds, None, "ours"
                )  # size measured on the scan
                tallies["no size"].add(truth, positions, seconds)
            for m, tally in tallies.items():
                f1s.setdefault(m, []).append(tally.f1)
            no_size = f"{tallies['no size'].f1:.2f}"
            rows.append(
                [name, protocol, *tallies["thesis"].cells(), *tallies["ours"].cells(), no_size]
            )
    return rows, f1s


def latency(runs: int) -> dict[str, tuple[float, float, float]]:
    """Median wall time, its 90th percentile and median process CPU time (ms) of one suggestion on a
    1280x720 scan with 10 seeds. CPU time is what the method costs; wall time also holds whatever
    else the machine is doing (the load average is printed beside the table)."""
    spec = TraySpec(rows=4, cols=5, width_px=1280, height_px=720)
    scan = render_tray_scan(spec)
    seeds = click_seeds(scan, "random", 10, np.random.default_rng(3))
    assert len(seeds) == 10
    out = {}
    for method in METHODS:
        run_method(scan, seeds, object_size(spec), method)  # warm-up (imports, caches)
        wall, cpu = [], []
        for _ in range(runs):
            c0 = time.process_time()
            wall.append(run_method(scan, seeds, object_size(spec), method)[1] * 1000)
            cpu.append((time.process_time() - c0) * 1000)
        out[method] = (
            float(np.median(wall)),
            float(np.percentile(wall, 90)),
            float(np.median(cpu)),
        )
    return out


def markdown(rows, f1s, lat) -> str:
    cols = ("R", "P", "F1", "med mm", "max mm", "ms")
    head = (
        ["scenario", "seeds"] + [f"{m} {c}" for m in METHODS for c in cols] + ["ours F1, no size"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    mean = {m: float(np.mean(v)) for m, v in f1s.items()}
    wins = sum(o >= t - 1e-9 for o, t in zip(f1s["ours"], f1s["thesis"], strict=True))
    lines.append("")
    lines.append(
        f"Mean F1: ours {mean['ours']:.3f}, thesis {mean['thesis']:.3f}; "
        f"ours >= thesis on {wins} of {len(rows)} rows; "
        f"ours without the object size (measured on the scan) {mean['no size']:.3f}."
    )
    lines.append(
        "Latency, 1280x720 scan, 10 seeds: "
        + ", ".join(
            f"{m} median {lat[m][0]:.1f} ms wall (p90 {lat[m][1]:.1f}), {lat[m][2]:.1f} ms CPU"
            for m in METHODS
        )
        + f" (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)."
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
