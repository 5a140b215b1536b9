"""Repeat trays: suggestions before any click, from a product's accepted picks on earlier trays.

For each product (cans, soap bars, boxes) the look is learned from `--earlier` rendered trays
(every product picked at its top-face centre and yaw, as a labeller accepts them), then found on
`--trays` new trays of it in random poses: turned anywhere, shifted, camera height and tilt varied,
a few products missing, position and yaw jitter, depth holes; the last tray of each product is
hex-packed. Products whose top-face centre falls outside the image are not counted (nobody can
label them from this scan). A suggestion is correct when it lies within 2 cm (3D) of a true top-face centre not
already taken by another suggestion. Only high-confidence suggestions (score >= HIGH_CONFIDENCE,
the ones offered with zero clicks) are judged:

- precision = correct / high-confidence suggestions, recall = products with a correct one / products;
- zero-click trays = trays whose high-confidence suggestions are all correct, cover every product and
  have their yaw within 10 degrees: the tray takes review, `a`, Enter;
- wrong product: the product's look on trays of the two other products (the first two of each,
  with and without their depth); any high-confidence suggestion there is a failure (the scan must
  say "none");
- CPU ms: process time of finding the product on one 1280x720 scan (learning is listed apart),
  with BLAS and OpenMP held to one thread.

    .venv/bin/python benchmarks/repeat.py                 # about a minute on one core
    .venv/bin/python benchmarks/repeat.py --trays 3 --earlier 1
    .venv/bin/python benchmarks/repeat.py --hard         # tilt, holes, jitter, noise
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field, replace  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402

from pickgrid.geometry import wrap_angle  # noqa: E402
from pickgrid.repeat import (  # noqa: E402
    HIGH_CONFIDENCE,
    Exemplar,
    RepeatResult,
    detect_repeats,
    learn_appearance,
)
from pickgrid.sim.tray import REPEAT_PRODUCTS, TrayScan, TraySpec, render_tray_scan  # noqa: E402

TOLERANCE = 0.02  # metres
YAW_TOLERANCE = np.deg2rad(10.0)  # radians
PRODUCTS = {  # the soap bars stand 4 x 3 here: a tray whose rows run the other way
    **REPEAT_PRODUCTS,
    "soap bars": replace(REPEAT_PRODUCTS["soap bars"], rows=4, cols=3),
}


@dataclass
class Row:
    trays: int = 0
    products: int = 0
    confident: int = 0
    correct: int = 0
    found: int = 0
    zero_click: int = 0
    yaw_errors: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    learn_ms: list[float] = field(default_factory=list)
    wrong_trays: int = 0
    wrong_confident: int = 0


def size_of(spec: TraySpec) -> tuple[float, float, float]:
    return (spec.width, spec.width if spec.shape == "cylinder" else spec.length, spec.height)


def random_pose(
    spec: TraySpec, rng: np.random.Generator, seed: int, hex_: bool, hard: bool = False
) -> TraySpec:
    """A random pose of the tray; `hard`: more tilt, depth holes, jitter and image noise."""
    cells = [(i, j) for i in range(spec.rows) for j in range(spec.cols)]
    k = int(rng.integers(0, 4))
    missing = tuple(cells[m] for m in rng.choice(len(cells), k, replace=False))
    return replace(
        spec,
        seed=seed,
        packing="hex" if hex_ else "rect",
        rows=spec.rows + (1 if hex_ else 0),
        yaw=float(rng.uniform(-np.pi, np.pi)),
        offset=(float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.03, 0.03))),
        missing=missing,
        camera_height=float(rng.uniform(0.65, 1.0) if hard else rng.uniform(0.7, 0.85)),
        camera_tilt=float(rng.uniform(0.1, 0.3) if hard else rng.uniform(0.0, 0.1)),
        jitter=0.005 if hard else 0.002,
        yaw_jitter=0.3 if hard else 0.05,
        hole_fraction=float(rng.choice([0.2, 0.3, 0.4] if hard else [0.0, 0.1, 0.2])),
        image_noise=8.0 if hard else 2.0,
    )


def exemplar(scan: TrayScan) -> Exemplar:
    picks = np.array([[*p.pixel, p.yaw] for p in scan.products])
    return Exemplar(scan.rgb, scan.depth_m, scan.camera, picks)


def judge(result: RepeatResult, scan: TrayScan, row: Row) -> None:
    H, W = scan.rgb.shape[:2]
    seen = [p for p in scan.products if 0 <= p.pixel[0] <= W - 1 and 0 <= p.pixel[1] <= H - 1]
    truth = np.array([p.centre_world for p in seen])
    yaws = np.array([p.yaw for p in seen])
    confident = result.confident
    row.trays += 1
    row.products += len(truth)
    row.confident += len(confident)
    if not confident:
        return
    pos = np.array([s.position for s in confident])
    cost = np.linalg.norm(pos[:, None] - truth[None], axis=2)
    r, c = linear_sum_assignment(cost)
    ok = cost[r, c] < TOLERANCE
    row.correct += int(ok.sum())
    row.found += int(ok.sum())
    yaw_err = np.array(
        [abs(wrap_angle(confident[a].yaw - yaws[b])) for a, b in zip(r, c, strict=True)]
    )
    row.yaw_errors.extend(np.rad2deg(yaw_err[ok]).tolist())
    all_right = int(ok.sum()) == len(confident) == len(truth)
    row.zero_click += int(all_right and bool(np.all(yaw_err < YAW_TOLERANCE)))


def run(trays: int, earlier: int, seed: int, hard: bool = False) -> dict[str, Row]:
    rng = np.random.default_rng(seed)
    looks = {}
    rows = {name: Row() for name in PRODUCTS}
    for name, spec in PRODUCTS.items():
        shown = [
            exemplar(render_tray_scan(random_pose(spec, rng, 1000 + k, hex_=False)))
            for k in range(earlier)
        ]
        started = time.process_time()
        looks[name] = learn_appearance(shown, size_of(spec))
        rows[name].learn_ms.append(1000 * (time.process_time() - started))
    for name, spec in PRODUCTS.items():
        for k in range(trays):
            scan = render_tray_scan(random_pose(spec, rng, 2000 + k, k == trays - 1, hard))
            started = time.process_time()
            result = detect_repeats(looks[name], scan.rgb, scan.depth_m, scan.camera)
            rows[name].cpu_ms.append(1000 * (time.process_time() - started))
            judge(result, scan, rows[name])
            for other in PRODUCTS:
                if other == name or k >= 2:
                    continue
                for depth in (scan.depth_m, np.full(scan.depth_m.shape, np.nan)):
                    wrong = detect_repeats(looks[other], scan.rgb, depth, scan.camera)
                    rows[other].wrong_trays += 1
                    rows[other].wrong_confident += len(wrong.confident)
    return rows


def server_path_ms(spec: TraySpec, earlier: int, runs: int = 3) -> float:
    """Median CPU ms of what the server does per upload with cold caches: decode the PNGs of the
    `earlier` scans and of the new one, learn the look, find it."""

    def png(scan: TrayScan) -> tuple[bytes, bytes]:
        bgr = cv2.cvtColor(scan.rgb, cv2.COLOR_RGB2BGR)
        return cv2.imencode(".png", bgr)[1].tobytes(), cv2.imencode(".png", scan.depth_raw)[
            1
        ].tobytes()

    def decode(blobs: tuple[bytes, bytes], scan: TrayScan) -> tuple[np.ndarray, np.ndarray]:
        rgb = cv2.cvtColor(
            cv2.imdecode(np.frombuffer(blobs[0], np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
        )
        raw = cv2.imdecode(np.frombuffer(blobs[1], np.uint8), cv2.IMREAD_UNCHANGED)
        return rgb, scan.camera.depth_metres(raw)

    scans = [
        render_tray_scan(replace(spec, seed=3000 + k, yaw=0.3 * k)) for k in range(earlier + 1)
    ]
    blobs = [png(scan) for scan in scans]
    times = []
    for _ in range(runs):
        started = time.process_time()
        shown = []
        for scan, blob in zip(scans[:-1], blobs[:-1], strict=True):
            rgb, depth = decode(blob, scan)
            picks = np.array([[*p.pixel, p.yaw] for p in scan.products])
            shown.append(Exemplar(rgb, depth, scan.camera, picks))
        rgb, depth = decode(blobs[-1], scans[-1])
        detect_repeats(learn_appearance(shown, size_of(spec)), rgb, depth, scans[-1].camera)
        times.append(1000 * (time.process_time() - started))
    return float(np.median(times))


def table(rows: dict[str, Row]) -> str:
    head = (
        "| product | trays | products | high-conf | precision | recall | zero-click trays | "
        "yaw err med/max (deg) | wrong-product trays: high-conf | CPU ms median (max) | learn ms |"
    )
    lines = [head, "|" + "---|" * 11]
    total = Row()
    for name, r in rows.items():
        lines.append(_line(name, r))
        for key in ("trays", "products", "confident", "correct", "found", "zero_click"):
            setattr(total, key, getattr(total, key) + getattr(r, key))
        for key in ("wrong_trays", "wrong_confident"):
            setattr(total, key, getattr(total, key) + getattr(r, key))
        total.yaw_errors += r.yaw_errors
        total.cpu_ms += r.cpu_ms
        total.learn_ms += r.learn_ms
    lines.append(_line("**all**", total))
    return "\n".join(lines)


def _line(name: str, r: Row) -> str:
    precision = r.correct / r.confident if r.confident else float("nan")
    recall = r.found / r.products if r.products else float("nan")
    yaw = f"{np.median(r.yaw_errors):.1f} / {np.max(r.yaw_errors):.1f}" if r.yaw_errors else "-"
    cpu = f"{np.median(r.cpu_ms):.0f} ({np.max(r.cpu_ms):.0f})" if r.cpu_ms else "-"
    learn = f"{np.median(r.learn_ms):.0f}" if r.learn_ms else "-"
    return (
        f"| {name} | {r.trays} | {r.products} | {r.confident} | {precision:.3f} | {recall:.3f} | "
        f"{r.zero_click}/{r.trays} | {yaw} | {r.wrong_trays}: {r.wrong_confident} | {cpu} | {learn} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trays", type=int, default=8, help="new trays per product (last: hex)")
    parser.add_argument("--earlier", type=int, default=2, help="earlier labelled trays per product")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--hard",
        action="store_true",
        help="tilt 0.1-0.3 rad, 20-40%% depth holes, 5 mm and "
        "0.3 rad jitter, image noise 8, camera 0.65-1.0 m (earlier trays stay easy)",
    )
    args = parser.parse_args()
    started = time.perf_counter()
    rows = run(args.trays, args.earlier, args.seed, args.hard)
    print(table(rows))
    server = {name: server_path_ms(spec, args.earlier) for name, spec in PRODUCTS.items()}
    print(
        "\nServer path per upload (decode the PNGs of the earlier scans and the new one, learn, "
        "find), CPU ms median: " + ", ".join(f"{name} {ms:.0f}" for name, ms in server.items())
    )
    print(
        f"\nHIGH_CONFIDENCE = {HIGH_CONFIDENCE}; 1280x720 scans; {args.earlier} earlier trays per "
        f"product{'; hard poses' if args.hard else ''}; wall {time.perf_counter() - started:.0f} s, "
        f"load average {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
