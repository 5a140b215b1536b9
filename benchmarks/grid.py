"""Grid inference: our method against the thesis method on simulated tray scans drawn at random.

Scenes come from families of trays (`FAMILIES`), each scene's parameters drawn per seed from wide
ranges (counts, sizes, loose pitch per axis, yaw, packing, print, lighting, depth quality), not
hand-picked; the camera height is set so that the array fits the 1280x720 scan. Every scene is rendered
once (`pickgrid.sim.tray`); for each seed protocol the same clicks (2 px noise) go to both methods in
this one process. A suggestion is correct when it lies within 2 cm (3D) of a true top-face centre, one
suggestion per product (Hungarian assignment). Recall = correct / products, precision = correct /
suggestions, F1 their harmonic mean (of the row's mean recall and precision); errors are over the
correct matches. "click mm" is the largest distance, on the pick face, from a labeller's click to
the suggestion nearest it (how far snapping moved a click). A last line times a 1280x720 scan with 10
seeds.

    .venv/bin/python benchmarks/grid.py                 # a few minutes on this shared machine
    .venv/bin/python benchmarks/grid.py --scenes 1 --trials 1 --latency-runs 10
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from pickgrid.grid import GridError, suggest_grid
from pickgrid.sim.tray import TraySpec, click_seeds, render_tray_scan

TOLERANCE = 0.02  # metres
PROTOCOLS = ("corners", "neighbours_far", "row", "random")
METHODS = ("thesis", "ours")
FOV = (np.deg2rad(69.0), 2 * np.arctan(np.tan(np.deg2rad(69.0) / 2) * 720 / 1280))


def _fit_camera(kw: dict) -> dict:
    """`kw` with camera_height set so that the whole array (and a margin) fits the scan."""
    spec = TraySpec(**kw)
    fw, fl = spec.footprint
    px, py = spec.spacing
    ex = (spec.cols - 1) * px + (0.5 * px if spec.packing == "hex" else 0.0) + fw
    ex += abs(spec.shear) * px * (spec.rows - 1) if spec.packing == "oblique" else 0.0
    ey = (spec.rows - 1) * py + fl
    c, s = abs(np.cos(spec.yaw)), abs(np.sin(spec.yaw))
    wx, wy = ex * c + ey * s + 0.08, ex * s + ey * c + 0.08
    fit = max(wx / (2 * np.tan(FOV[0] / 2)), wy / (2 * np.tan(FOV[1] / 2)))
    height = fit / (1.0 - 0.5 * spec.camera_tilt) + spec.height
    return {**kw, "camera_height": float(np.clip(height, 0.45, 2.0))}


def _cans(r: np.random.Generator) -> dict:
    d = r.uniform(0.045, 0.09)
    packing = str(r.choice(["rect", "hex", "oblique"]))
    gaps = (
        r.uniform(0.001, 0.35 * d, 2) if packing == "rect" else np.full(2, r.uniform(0.001, 0.01))
    )
    pitch = (d + gaps[0], d + gaps[1]) if packing != "hex" else None
    return dict(
        shape="cylinder", width=d, length=d, height=r.uniform(0.05, 0.15), packing=packing,
        shear=r.uniform(0.2, 0.4) if packing == "oblique" else 0.0, pitch=pitch,
        rows=int(r.integers(2, 7)), cols=int(r.integers(2, 9)), yaw=r.uniform(-0.6, 0.6),
        jitter=r.uniform(0.0, 0.003), yaw_jitter=r.uniform(0.0, 1.0),
    )  # fmt: skip


def _bars(r: np.random.Generator) -> dict:
    w = r.uniform(0.02, 0.04)
    length = w * r.uniform(2.5, 5.0)
    pitch = (w * r.uniform(1.1, 2.2), length * r.uniform(1.05, 1.6))
    return dict(
        shape="box", width=w, length=length, height=r.uniform(0.015, 0.04), pitch=pitch,
        rows=int(r.integers(2, 5)), cols=int(r.integers(5, 15)), yaw=r.uniform(-0.8, 0.8),
    )  # fmt: skip


def _printed_boxes(r: np.random.Generator) -> dict:
    w = r.uniform(0.12, 0.2)
    return dict(
        shape="box", texture="photo", width=w, length=w * r.uniform(1.1, 1.5),
        height=r.uniform(0.05, 0.12), rows=int(r.integers(1, 3)), cols=int(r.integers(2, 4)),
        flavours=True, light_gradient=r.uniform(0.0, 0.3), yaw=r.uniform(-0.3, 0.3),
        pitch=None if r.random() < 0.5 else (w + r.uniform(0.002, 0.03), w * 1.6),
    )  # fmt: skip


def _flat_depth(r: np.random.Generator) -> dict:
    kw = _cans(r) if r.random() < 0.5 else _boxes(r)
    return {**kw, "depth_mode": "flat", "flavours": True, "light_gradient": r.uniform(0.0, 0.3)}


def _rgb_only(r: np.random.Generator) -> dict:
    kw = _cans(r) if r.random() < 0.5 else _boxes(r)
    return {**kw, "depth_mode": "none", "light_gradient": r.uniform(0.0, 0.3)}


def _boxes(r: np.random.Generator) -> dict:
    w = r.uniform(0.05, 0.1)
    length = w * r.uniform(1.0, 1.8)
    loose = (w + r.uniform(0.002, 0.03), length + r.uniform(0.002, 0.03))
    return dict(
        shape="box", texture=str(r.choice(["label", "plain"])), width=w, length=length,
        height=r.uniform(0.03, 0.1), rows=int(r.integers(2, 7)), cols=int(r.integers(2, 8)),
        yaw=r.uniform(-0.5, 0.5), pitch=None if r.random() < 0.5 else loose,
    )  # fmt: skip


def _poor_depth(r: np.random.Generator) -> dict:
    return {
        **_cans(r),
        "hole_fraction": r.uniform(0.1, 0.4),
        "camera_tilt": r.uniform(0.0, 0.35),
        "missing": ((0, 1),) if r.random() < 0.5 else (),
    }


FAMILIES: dict[str, tuple[Callable[[np.random.Generator], dict], tuple[str, ...]]] = {
    "cans: rect/hex/oblique, loose pitch per axis": (_cans, PROTOCOLS),
    "elongated bars, loose, several yaws, long rows": (_bars, PROTOCOLS),
    "large printed boxes, few per tray": (_printed_boxes, (*PROTOCOLS, "all")),
    "boxes: labelled or plain": (_boxes, PROTOCOLS),
    "flat depth (no contrast), mixed flavours": (_flat_depth, PROTOCOLS),
    "RGB only (no depth), lighting gradient": (_rgb_only, PROTOCOLS),
    "poor depth: holes, tilt, a missing product": (_poor_depth, PROTOCOLS),
}


def scene(family: str, seed: int) -> TraySpec:
    """The tray of `family` drawn with `seed`: every parameter from the family's ranges."""
    draw, _ = FAMILIES[family]
    kw = _fit_camera(draw(np.random.default_rng([seed, 97])))
    if kw.get("missing"):
        kw["missing"] = tuple(c for c in kw["missing"] if c[0] < kw["rows"] and c[1] < kw["cols"])
    return TraySpec(**kw, seed=seed)


@dataclass
class Tally:
    recall: list[float] = field(default_factory=list)
    precision: list[float] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    latency: list[float] = field(default_factory=list)
    moved: list[float] = field(default_factory=list)  # mm from each click to its nearest suggestion

    def add(self, truth: np.ndarray, positions: np.ndarray, seconds: float, clicks) -> None:
        self.latency.append(seconds)
        if len(positions) == 0:
            self.recall.append(0.0)
            self.precision.append(0.0)
            return
        d = np.linalg.norm(positions[:, None] - truth[None], axis=2)
        # the most pairs within the tolerance, then the nearest (as benchmarks/grid_real.py): a
        # match that only minimised the summed distance could pair a suggestion past the
        # tolerance to keep another pair short
        far = d >= TOLERANCE
        rows, cols = linear_sum_assignment(np.where(far, d + far.size * TOLERANCE, d))
        good = d[rows, cols] < TOLERANCE
        self.recall.append(good.sum() / len(truth))
        self.precision.append(good.sum() / len(positions))
        self.errors.extend((d[rows, cols][good] * 1000).tolist())
        if clicks is not None:
            gaps = np.linalg.norm(clicks[:, None] - positions[None], axis=2).min(axis=1)
            self.moved.extend((gaps[np.isfinite(gaps)] * 1000).tolist())

    @property
    def f1(self) -> float:
        r, p = np.mean(self.recall), np.mean(self.precision)
        return 0.0 if r + p == 0 else float(2 * r * p / (r + p))

    def cells(self) -> list[str]:
        med = f"{np.median(self.errors):.1f}" if self.errors else "-"
        mx = f"{np.max(self.errors):.1f}" if self.errors else "-"
        moved = f"{np.max(self.moved):.1f}" if self.moved else "-"
        return [
            f"{np.mean(self.recall):.2f}",
            f"{np.mean(self.precision):.2f}",
            f"{self.f1:.2f}",
            med,
            mx,
            moved,
            f"{1000 * np.median(self.latency):.0f}",
        ]


def run_method(scan, seeds, size, method: str) -> tuple[np.ndarray, float, np.ndarray | None]:
    """Suggested positions (N, 3), seconds, and the clicks on the result's pick face (M, 3)."""
    start = time.perf_counter()
    try:
        result = suggest_grid(scan.rgb, scan.depth_m, scan.camera, seeds, size, method=method)
        positions = np.array([s["position"] for s in result.suggestions]).reshape(-1, 3)
        origin, dirs = scan.camera.rays_world(seeds[:, :2])
        clicks = result.grid.plane.intersect(origin, dirs)
    except GridError as exc:  # a method failing on valid input scores nothing on that trial
        print(f"  {method} raised: {exc}", file=sys.stderr)
        positions, clicks = np.zeros((0, 3)), None
    return positions, time.perf_counter() - start, clicks


def object_size(spec: TraySpec) -> tuple[float, float, float]:
    return (spec.width, spec.length if spec.shape == "box" else spec.width, spec.height)


def benchmark(scenes: int, trials: int) -> tuple[list[list[str]], dict[str, list[float]]]:
    rows: list[list[str]] = []
    f1s: dict[str, list[float]] = {}
    for family, (_, protocols) in FAMILIES.items():
        tallies = {(p, m): Tally() for p in protocols for m in METHODS}
        for k in range(scenes):
            spec = scene(family, k)
            scan = render_tray_scan(spec)
            truth = np.array([p.centre_world for p in scan.products])
            if len(truth) < 2:
                continue
            for protocol in protocols:
                for trial in range(trials):
                    rng = np.random.default_rng(1000 * trial + 7)
                    seeds = click_seeds(scan, protocol, 5, rng)
                    if len(seeds) < 2:  # e.g. a row of one product: no protocol to follow
                        continue
                    for method in METHODS:
                        positions, seconds, clicks = run_method(
                            scan, seeds, object_size(spec), method
                        )
                        tallies[(protocol, method)].add(truth, positions, seconds, clicks)
        for protocol in protocols:
            for m in METHODS:
                f1s.setdefault(m, []).append(tallies[(protocol, m)].f1)
            rows.append(
                [
                    family,
                    protocol,
                    *tallies[(protocol, "thesis")].cells(),
                    *tallies[(protocol, "ours")].cells(),
                ]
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


def markdown(rows, f1s, lat, moved_ours: float) -> str:
    cols = ("R", "P", "F1", "med mm", "max mm", "click mm", "ms")
    head = ["scenes", "seeds"] + [f"{m} {c}" for m in METHODS for c in cols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    mean = {m: float(np.mean(v)) for m, v in f1s.items()}
    worse = [
        f"{r[0]} / {r[1]}"
        for r, o, t in zip(rows, f1s["ours"], f1s["thesis"], strict=True)
        if o < t - 1e-9
    ]
    lines.append("")
    lines.append(
        f"Mean F1: ours {mean['ours']:.3f}, thesis {mean['thesis']:.3f}; "
        f"ours >= thesis on {len(rows) - len(worse)} of {len(rows)} rows"
        + (f" (below on: {'; '.join(worse)})" if worse else "")
        + f"; largest click moved by our snapping {moved_ours:.1f} mm."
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
    parser.add_argument("--scenes", type=int, default=3, help="scenes drawn per family (default 3)")
    parser.add_argument("--trials", type=int, default=2, help="click draws per scene (default 2)")
    parser.add_argument(
        "--latency-runs", type=int, default=30, help="timed runs for the latency row"
    )
    args = parser.parse_args()
    start = time.perf_counter()
    rows, f1s = benchmark(args.scenes, args.trials)
    lat = latency(args.latency_runs)
    moved = max((float(r[2 + 7 + 5]) for r in rows if r[2 + 7 + 5] != "-"), default=0.0)
    print(markdown(rows, f1s, lat, moved))
    print(
        f"\n({time.perf_counter() - start:.0f} s, {args.scenes} scenes x {args.trials} trials per row)"
    )


if __name__ == "__main__":
    main()
