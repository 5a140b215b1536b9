"""Auto-orientation benchmark: the thesis registration against ours on the same rendered in-hand scans.

    .venv/bin/python benchmarks/orient.py [--scans 30] [--products 2] [--seed 0]

For each scenario, `--products` seeded products are object-scanned (12 views) and modelled once, then
`--scans` in-hand views with random yaw, grasp offset and tilt are split among them. Both methods see
the very same views. Printed per scenario and method:

- within 30 / within 5: share of scans whose answer lies within 30 / 5 degrees of the true yaw. On the
  ambiguous scenarios (featureless, half-turn prints) an answer counts when the reported yaw or one of
  the reported alternatives is within the bound; a null answer never counts.
- median err: median absolute yaw error in degrees, a null answer counting as 180.
- conf-wrong: answers with confidence >= 0.5 and error > 30 degrees (the worst outcome).
- answered: share of non-null answers. symmetric: share reported as a half-turn repeat. latency: median milliseconds of `estimate_orientation`
  (segmentation, features, matching, registration), single-threaded (BLAS and OpenCV).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one thread each: latencies of one call, no oversubscription

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from pickgrid.geometry import wrap_angle  # noqa: E402
from pickgrid.orient import build_object_model, estimate_orientation  # noqa: E402
from pickgrid.sim.inhand import (  # noqa: E402
    HARD,
    Conditions,
    make_product,
    render_inhand_view,
    render_object_scan,
)

METHODS = ("thesis", "ours")
CONFIDENT = 0.5


@dataclass(frozen=True)
class Scenario:
    name: str
    kind: str
    print_kind: str
    conditions: Conditions

    @property
    def unambiguous(self) -> bool:
        return self.print_kind == "label"


SCENARIOS = (
    Scenario("can, label", "cylinder", "label", Conditions()),
    Scenario("box, printed", "box", "label", Conditions()),
    Scenario("can, dim+blur+tilt", "cylinder", "label", HARD),
    Scenario("can, featureless", "cylinder", "plain", Conditions()),
    Scenario("can, half-turn print", "cylinder", "half_turn", Conditions()),
    Scenario("box, same print front/back", "box", "half_turn", Conditions()),
)


def error_deg(result, true_yaw: float) -> float:
    """Smallest |error| in degrees over the reported yaw and alternatives; 180 for a null answer."""
    if result.object_yaw is None:
        return 180.0
    candidates = [result.object_yaw, *result.alternatives]
    return float(min(abs(np.rad2deg(wrap_angle(c - true_yaw))) for c in candidates))


def run_scenario(scn: Scenario, n_scans: int, n_products: int, seed: int) -> dict[str, list[tuple]]:
    """Per method, (error_deg, confidence, answered, latency_s, symmetric) for each of the scenario's scans."""
    rows: dict[str, list[tuple]] = {m: [] for m in METHODS}
    rng = np.random.default_rng(seed)
    for k in range(n_products):
        product = make_product(scn.kind, scn.print_kind, seed=seed * 100 + k + 1)
        scan = render_object_scan(product, 12, seed=seed * 100 + k)
        views = [(rgb, scan.camera.depth_metres(d), T) for rgb, d, T in scan.views]
        model = build_object_model(views, scan.camera, product.size)
        for i in range(k, n_scans, n_products):
            view = render_inhand_view(
                product,
                rng.uniform(-np.pi, np.pi),
                seed=seed * 10_000 + i,
                conditions=scn.conditions,
                T_gripper_body_scan=scan.T_gripper_body,
            )
            depth = view.camera.depth_metres(view.depth_raw)
            for method in METHODS:
                res = estimate_orientation(
                    model, view.rgb, depth, view.camera, view.T_world_gripper, method=method
                )
                err = error_deg(res, view.true_yaw)
                rows[method].append(
                    (err, res.confidence, res.object_yaw is not None, res.latency_s, res.symmetric)
                )
    return rows


def summarise(rows: list[tuple]) -> dict[str, float]:
    err = np.array([r[0] for r in rows])
    conf = np.array([r[1] for r in rows])
    return {
        "within30": float(np.mean(err <= 30.0)),
        "within5": float(np.mean(err <= 5.0)),
        "median_err": float(np.median(err)),
        "conf_wrong": int(np.sum((conf >= CONFIDENT) & (err > 30.0))),
        "answered": float(np.mean([r[2] for r in rows])),
        "symmetric": float(np.mean([r[4] for r in rows])),
        "latency_ms": float(1000.0 * np.median([r[3] for r in rows])),
        "n": len(rows),
    }


def print_table(results: dict[str, dict[str, dict[str, float]]]) -> None:
    head = "| scenario | method | scans | within 30 | within 5 | median err (deg) | conf-wrong | answered | symmetric | latency (ms) |"
    print(head)
    print("|" + "---|" * 10)
    for name, by_method in results.items():
        for method, s in by_method.items():
            print(
                f"| {name} | {method} | {s['n']} | {100 * s['within30']:.1f}% | {100 * s['within5']:.1f}% "
                f"| {s['median_err']:.2f} | {s['conf_wrong']} | {100 * s['answered']:.0f}% | {100 * s['symmetric']:.0f}% | {s['latency_ms']:.1f} |"
            )


def check_targets(results, all_rows) -> list[str]:
    """The issue's done-when criteria; returns the failures."""
    failures = []
    unamb = [scn.name for scn in SCENARIOS if scn.unambiguous and scn.name in results]
    ours_unamb = summarise([r for name in unamb for r in all_rows[name]["ours"]])
    if ours_unamb["within30"] < 0.99:
        failures.append(
            f"ours within 30 deg on unambiguous scans {100 * ours_unamb['within30']:.1f}% < 99%"
        )
    if ours_unamb["median_err"] >= 2.0:
        failures.append(f"ours median error {ours_unamb['median_err']:.2f} deg >= 2")
    for scn in SCENARIOS:
        if scn.name not in results:
            continue
        ours, thesis = results[scn.name]["ours"], results[scn.name]["thesis"]
        if not scn.unambiguous and ours["conf_wrong"] > 0:
            failures.append(f"{scn.name}: ours confident and wrong {ours['conf_wrong']} times")
        if ours["within30"] < thesis["within30"]:
            failures.append(f"{scn.name}: ours less accurate than the thesis")
    lat = {m: np.median([r[3] for name in all_rows for r in all_rows[name][m]]) for m in METHODS}
    if lat["ours"] > lat["thesis"]:
        failures.append(
            f"ours median latency {1000 * lat['ours']:.1f} ms > thesis {1000 * lat['thesis']:.1f} ms"
        )
    print(
        f"\noverall median latency: thesis {1000 * lat['thesis']:.1f} ms, ours {1000 * lat['ours']:.1f} ms"
    )
    print(
        f"ours on the {ours_unamb['n']} unambiguous scans: {100 * ours_unamb['within30']:.1f}% within 30 deg, "
        f"median error {ours_unamb['median_err']:.2f} deg"
    )
    return failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=30, help="in-hand scans per scenario")
    parser.add_argument(
        "--products", type=int, default=2, help="products (object scans) per scenario"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    start = time.perf_counter()
    results, all_rows = {}, {}
    for scn in SCENARIOS:
        rows = run_scenario(scn, args.scans, args.products, args.seed)
        all_rows[scn.name] = rows
        results[scn.name] = {m: summarise(rows[m]) for m in METHODS}
        print(f"  {scn.name}: done ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    print_table(results)
    failures = check_targets(results, all_rows)
    print(f"\nwall time {time.perf_counter() - start:.0f} s")
    for f in failures:
        print(f"TARGET MISSED: {f}")
    print("all targets met" if not failures else f"{len(failures)} target(s) missed")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
