"""Grid inference on real photographs: our method against the thesis method.

The photographs and their hand-checked truth live in `benchmarks/data/real/` (see SOURCES.md there).
For every photo and click protocol the seeds are the true top-face centres of the products a
labeller would click, in click order (the first two in one row), with the true yaw; both methods get
the same seeds, scan and object size in this one process, through `pickgrid.grid.suggest_grid`.

A suggestion is correct when it lies within TOLERANCE x the product's smaller footprint side (in
pixels) of a true centre, one suggestion per product (Hungarian assignment). Recall = correct /
products, precision = correct / suggestions, F1 their harmonic mean; errors are over the correct
matches, in pixels and in millimetres at the top face.

Photos without intrinsics or depth get a pinhole camera from the image size (FOV_X_DEG horizontal
field of view, looking straight down) whose distance to the top faces makes the product's assumed
size match its footprint in pixels, and an all-zero depth image (an RGB-only scan). The RGB-D frame
uses its own depth, intrinsics and camera pose; its product size is measured on its depth.

`--depth flat` gives the RGB photographs a flat depth image at the top faces' distance instead (an
array without depth contrast), so that a depth-only method can run on them too. The random protocol
averages `--trials` click draws.

A method that raises on a row scores nothing there; the error is printed under the table. The
request's time budget (`pickgrid.grid.TIME_BUDGET`, the API's guard) is lifted here, so that the
scores do not depend on how busy the machine is; the time each row took is its own column.

Photos whose truth says `"held_out": true` were added after the method was developed, to be scored
once, as they come out (a held-out check: the method was tuned while watching the others); their
rows say "(held out)". A photo that was held out once and then developed on says `"held_out":
false` with `"held_out_until"` (the date it stopped being held out): it is a development photo.
Under the table the mean F1 is given over every row, over the development photos and over the
held-out photos.

    .venv/bin/python benchmarks/grid_real.py                       # about a minute
    .venv/bin/python benchmarks/grid_real.py --photo peas_grid --protocol row --overlays /tmp/ov
    .venv/bin/python benchmarks/grid_real.py --depth flat
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from pickgrid.geometry import CameraModel
from pickgrid.grid import suggest_grid

DATA = Path(__file__).resolve().parent / "data" / "real"
TOLERANCE = 0.25  # x the smaller footprint side: a suggestion this close to a centre is correct
FOV_X_DEG = 60.0  # horizontal field of view assumed for photographs without intrinsics
PROTOCOLS = ("corners", "neighbours", "row", "random")
METHODS = ("thesis", "ours")
RANDOM_SEEDS = 5  # clicks in the "random" protocol
DEPTH_MODES = ("zero", "flat")
R_DOWN = np.diag([1.0, -1.0, -1.0])  # camera looking straight down: x = world x, z = world -z


@dataclass
class Photo:
    """One photograph, its camera model and its truth (pixel centres by lattice index)."""

    name: str
    lattice: str
    rgb: np.ndarray  # (H, W, 3) uint8 RGB
    depth_m: np.ndarray  # (H, W) float metres, 0 = none
    camera: CameraModel
    object_size: tuple[float, float, float]  # width (along yaw), length, height in metres
    footprint_px: tuple[float, float]
    yaw: float
    sites: dict[tuple[int, int], np.ndarray]  # every site of the array, (u, v)
    present: list[tuple[int, int]]  # sites holding a product
    ignored: list[tuple[int, int]]  # sites whose content is ambiguous (scored neither way)
    mm_per_px: float  # at the top faces
    scale: str  # "depth" (measured) or "assumed" (from the assumed product size)
    tolerance: float = TOLERANCE  # x the smaller footprint side
    held_out: bool = False  # added after the method was developed, scored once (see SOURCES.md)
    held_out_until: str | None = None  # held out once, developed on since this date

    @property
    def truth(self) -> np.ndarray:
        return np.array([self.sites[c] for c in self.present]).reshape(-1, 2)

    @property
    def ignored_uv(self) -> np.ndarray:
        return np.array([self.sites[c] for c in self.ignored]).reshape(-1, 2)

    @property
    def tolerance_px(self) -> float:
        return self.tolerance * min(self.footprint_px)


def photo_names() -> list[str]:
    return sorted(p.stem for p in DATA.glob("*.json"))


def load_photo(name: str, depth_mode: str = "zero") -> Photo:
    """Photo `name` from DATA. depth_mode (RGB photographs only): "zero", an all-zero depth image
    (an RGB-only scan), or "flat", a depth image at the top faces' distance everywhere (what a depth
    camera sees over an array with no depth contrast)."""
    if depth_mode not in DEPTH_MODES:
        raise ValueError(f"depth_mode: expected one of {DEPTH_MODES}, got {depth_mode!r}")
    spec = json.loads((DATA / f"{name}.json").read_text())
    bgr = cv2.imread(str(DATA / spec["image"]), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FileNotFoundError(f"{name}: cannot read {spec['image']}")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    H, W = rgb.shape[:2]
    sites = {tuple(s["index"]): np.array([s["u"], s["v"]], float) for s in spec["sites"]}
    present = [tuple(s["index"]) for s in spec["sites"] if s["present"]]
    ignored = [tuple(s["index"]) for s in spec["sites"] if s["present"] is None]
    fp = (float(spec["footprint_px"][0]), float(spec["footprint_px"][1]))
    product = spec["product"]
    if "camera" in spec:  # a real RGB-D frame: its own intrinsics, pose and depth
        cam = spec["camera"]
        raw = cv2.imread(str(DATA / cam["depth"]), cv2.IMREAD_UNCHANGED)
        depth = raw.astype(float) * float(cam["depth_scale"])
        camera = CameraModel(
            K=np.array(cam["K"], float),
            depth_scale=float(cam["depth_scale"]),
            T_world_camera=np.array(cam["T_world_camera"], float),
        )
        z = _median_depth(depth, np.array([sites[c] for c in present]), min(fp) / 4)
        m_per_px = z / float(camera.K[0, 0])
        size = (fp[0] * m_per_px, fp[1] * m_per_px, float(product["height_m"]))
        scale = "depth"
    else:  # an RGB photograph: stated field of view, scale from the assumed product size
        size_m = product["size_m"]
        size = (float(size_m[0]), float(size_m[1]), float(size_m[2]))
        m_per_px = size[0] / fp[0]
        f = 0.5 * W / np.tan(np.radians(FOV_X_DEG) / 2)
        distance = f * m_per_px  # camera to the top faces
        K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1.0]])
        T = np.eye(4)
        T[:3, :3] = R_DOWN
        T[:3, 3] = [0.0, 0.0, size[2] + distance]  # the table at z = 0, top faces at z = height
        camera = CameraModel(K=K, depth_scale=0.001, T_world_camera=T)
        depth = np.zeros((H, W)) if depth_mode == "zero" else np.full((H, W), distance)
        scale = "assumed"
    return Photo(
        name=name,
        lattice=spec["lattice"],
        rgb=rgb,
        depth_m=depth,
        camera=camera,
        object_size=size,
        footprint_px=fp,
        yaw=float(spec["yaw"]),
        sites=sites,
        present=present,
        ignored=ignored,
        mm_per_px=1000 * m_per_px,
        scale=scale,
        held_out=bool(spec.get("held_out", False)),
        held_out_until=spec.get("held_out_until"),
    )


def _median_depth(depth: np.ndarray, uv: np.ndarray, half: float) -> float:
    values = []
    for u, v in uv:
        r = int(max(1, half))
        patch = depth[int(v) - r : int(v) + r + 1, int(u) - r : int(u) + r + 1]
        values.extend(patch[patch > 0].tolist())
    if not values:
        raise ValueError("no valid depth at the true centres")
    return float(np.median(values))


def seed_cells(photo: Photo, protocol: str, rng: np.random.Generator) -> list[tuple[int, int]]:
    """The cells a labeller clicks, in click order; the first two share a row or a column.

    corners: the four corners; neighbours: a corner, its row and column neighbours, the far corner;
    row: the whole first row that holds two products or more; random: RANDOM_SEEDS products, the
    first two in one row. A wanted cell whose site is empty (or not in the array) is replaced by
    the nearest product.
    """
    present = photo.present
    R = 1 + max(i for i, _ in photo.sites)
    C = 1 + max(j for _, j in photo.sites)
    full_rows = sorted({i for i, _ in present if sum(1 for c in present if c[0] == i) >= 2})
    if protocol == "corners":
        wanted = [(0, 0), (0, C - 1), (R - 1, C - 1), (R - 1, 0)]
    elif protocol == "neighbours":
        wanted = [(0, 0), (0, 1), (1, 0), (R - 1, C - 1)]
    elif protocol == "row":
        wanted = sorted(c for c in present if c[0] == full_rows[0])
    elif protocol == "random":
        row = full_rows[int(rng.integers(len(full_rows)))]
        in_row = [c for c in present if c[0] == row]
        first2 = [in_row[k] for k in rng.choice(len(in_row), 2, replace=False)]
        rest = [c for c in present if c not in first2]
        k = min(RANDOM_SEEDS - 2, len(rest))
        wanted = first2 + [rest[m] for m in rng.choice(len(rest), k, replace=False)]
    else:
        raise ValueError(f"protocol: expected one of {PROTOCOLS}, got {protocol!r}")
    cells: list[tuple[int, int]] = []
    for cell in wanted:
        near = min(present, key=lambda c: (abs(c[0] - cell[0]) + abs(c[1] - cell[1]), c))
        if near not in cells:
            cells.append(near)
    a = cells[0]
    if len(cells) < 2 or (cells[1][0] != a[0] and cells[1][1] != a[1]):
        # the contract: the first two in one row or column; take the nearest such product
        partners = [c for c in present if c != a and (c[0] == a[0] or c[1] == a[1])]
        second = min(partners, key=lambda c: (abs(c[0] - a[0]) + abs(c[1] - a[1]), c))
        cells = [a, second] + [c for c in cells[1:] if c != second]
    return cells


def click_seeds(photo: Photo, cells: list[tuple[int, int]]) -> np.ndarray:
    return np.array([[*photo.sites[c], photo.yaw] for c in cells], float)


@dataclass
class Score:
    recall: float = 0.0
    precision: float = 0.0
    errors_px: list[float] = field(default_factory=list)
    seconds: float = 0.0
    count: int = 0
    error: str | None = None
    uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def f1(self) -> float:
        r, p = self.recall, self.precision
        return 0.0 if r + p == 0 else 2 * r * p / (r + p)


def score(photo: Photo, uv: np.ndarray) -> Score:
    """Hungarian match of the suggestions `uv` (N, 2) to the true centres: the most pairs within
    the tolerance, and among those the nearest (a match that only minimised the summed distance
    paired a suggestion with a centre past the tolerance to keep another pair short, and a
    correct suggestion more could lower the score). A suggestion on an ignored site (within the
    tolerance, nearer to it than to any product) is left out."""
    truth = photo.truth
    ignored = photo.ignored_uv
    if len(uv) and len(ignored):
        d_ign = np.linalg.norm(uv[:, None] - ignored[None], axis=2).min(axis=1)
        d_true = np.linalg.norm(uv[:, None] - truth[None], axis=2).min(axis=1)
        uv = uv[~((d_ign < photo.tolerance_px) & (d_ign < d_true))]
    if len(uv) == 0:
        return Score(uv=uv)
    d = np.linalg.norm(uv[:, None] - truth[None], axis=2)
    far = d >= photo.tolerance_px
    # a pair past the tolerance costs more than every pair within it together
    rows, cols = linear_sum_assignment(np.where(far, d + far.size * photo.tolerance_px, d))
    good = d[rows, cols] < photo.tolerance_px
    return Score(
        recall=good.sum() / len(truth),
        precision=good.sum() / len(uv),
        errors_px=d[rows, cols][good].tolist(),
        count=len(uv),
        uv=uv,
    )


def run(photo: Photo, seeds: np.ndarray, method: str) -> Score:
    start = time.perf_counter()
    try:
        result = suggest_grid(
            photo.rgb,
            photo.depth_m,
            photo.camera,
            seeds,
            photo.object_size,
            method=method,
            time_budget=None,  # accuracy must not depend on how busy the machine is
        )
    except Exception as exc:  # a method failing on valid input scores nothing on that row
        return Score(seconds=time.perf_counter() - start, error=f"{type(exc).__name__}: {exc}")
    seconds = time.perf_counter() - start
    uv = np.array([[s["u"], s["v"]] for s in result.suggestions], float).reshape(-1, 2)
    out = score(photo, uv)
    out.seconds = seconds
    return out


def draw_overlay(photo: Photo, protocol: str, seeds: np.ndarray, scores: dict[str, Score], path):
    """Truth circles of the tolerance's radius (green; red = empty site, grey = ignored), ours
    (magenta crosses), seeds (yellow)."""
    scale = max(1.0, 800 / max(photo.rgb.shape[:2]))
    im = cv2.cvtColor(photo.rgb, cv2.COLOR_RGB2BGR)
    im = cv2.resize(im, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    r = max(2, int(round(photo.tolerance_px * scale)))
    for cell, uv in photo.sites.items():
        colour = _site_colour(photo, cell)
        cv2.circle(im, _pt(uv, scale), r, colour, 1, cv2.LINE_AA)
    for uv in scores["ours"].uv:
        cv2.drawMarker(im, _pt(uv, scale), (255, 0, 255), cv2.MARKER_CROSS, 2 * r, 2)
    for uv in seeds[:, :2]:
        cv2.drawMarker(im, _pt(uv, scale), (0, 255, 255), cv2.MARKER_TILTED_CROSS, r, 1)
    ours, thesis = scores["ours"], scores["thesis"]
    text = f"{photo.name} {protocol}: ours F1 {ours.f1:.2f} ({ours.count}), thesis {thesis.f1:.2f}"
    cv2.putText(im, text, (5, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(im, text, (5, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), im)


def draw_truth(photo: Photo, path) -> None:
    """The truth alone, for checking it by eye: footprints (green; red = empty, grey = ignored)."""
    scale = max(1.0, 800 / max(photo.rgb.shape[:2]))
    im = cv2.cvtColor(photo.rgb, cv2.COLOR_RGB2BGR)
    im = cv2.resize(im, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    w, length = (scale * x for x in photo.footprint_px)
    for cell, uv in photo.sites.items():
        colour = _site_colour(photo, cell)
        box = cv2.boxPoints(((uv[0] * scale, uv[1] * scale), (w, length), np.degrees(photo.yaw)))
        cv2.polylines(im, [np.round(box).astype(np.int32)], True, colour, 1, cv2.LINE_AA)
        cv2.drawMarker(im, _pt(uv, scale), colour, cv2.MARKER_CROSS, 8, 1)
    cv2.imwrite(str(path), im, [cv2.IMWRITE_JPEG_QUALITY, 80])


def _site_colour(photo: Photo, cell: tuple[int, int]) -> tuple[int, int, int]:
    """BGR: green = a product, red = an empty site, grey = ignored (ambiguous)."""
    if cell in photo.present:
        return (0, 220, 0)
    return (160, 160, 160) if cell in photo.ignored else (0, 0, 255)


def _pt(uv, scale: float) -> tuple[int, int]:
    return int(round(uv[0] * scale)), int(round(uv[1] * scale))


def benchmark(
    photos: list[str],
    protocols: list[str],
    overlays: Path | None,
    trials: int = 3,
    depth_mode: str = "zero",
    tolerance: float = TOLERANCE,
) -> tuple[list[dict[str, Any]], list[str]]:
    """One row per photo x protocol; the random protocol averages `trials` click draws."""
    rows: list[dict[str, Any]] = []
    notes: list[str] = []
    for name in photos:
        photo = dataclasses.replace(load_photo(name, depth_mode), tolerance=tolerance)
        for protocol in protocols:
            runs: dict[str, list[Score]] = {m: [] for m in METHODS}
            first_seeds = None
            for trial in range(trials if protocol == "random" else 1):
                cells = seed_cells(photo, protocol, np.random.default_rng(7 + trial))
                seeds = click_seeds(photo, cells)
                first_seeds = seeds if first_seeds is None else first_seeds
                for m in METHODS:
                    runs[m].append(run(photo, seeds, m))
            scores = {m: combine(r) for m, r in runs.items()}
            for m, r in runs.items():
                raised = sorted({sc.error for sc in r if sc.error})
                draws = (
                    f" ({sum(1 for sc in r if sc.error)} of {len(r)} draws)" if len(r) > 1 else ""
                )
                notes += [f"{name} / {protocol} / {m}{draws}: {e}" for e in raised]
            rows.append({"photo": photo, "protocol": protocol, "seeds": len(first_seeds), **scores})
            if overlays is not None:
                overlays.mkdir(parents=True, exist_ok=True)
                draw_overlay(
                    photo, protocol, first_seeds, scores, overlays / f"{name}_{protocol}.png"
                )
    return rows, notes


def combine(scores: list[Score]) -> Score:
    """Mean recall and precision over click draws, errors pooled, median time; overlays show the
    first draw. A draw that raised counts as recall = precision = 0."""
    errors = [s.error for s in scores if s.error]
    return Score(
        recall=float(np.mean([s.recall for s in scores])),
        precision=float(np.mean([s.precision for s in scores])),
        errors_px=[e for s in scores for e in s.errors_px],
        seconds=float(np.median([s.seconds for s in scores])),
        count=scores[0].count,
        error=errors[0] if len(errors) == len(scores) else None,
        uv=scores[0].uv,
    )


def markdown(rows: list[dict[str, Any]], notes: list[str]) -> str:
    tolerance = rows[0]["photo"].tolerance if rows else TOLERANCE
    head = [
        "photo",
        "protocol",
        "seeds",
        "thesis R",
        "thesis P",
        "thesis F1",
        "ours R",
        "ours P",
        "ours F1",
        "ours med px",
        "ours med mm",
        "thesis ms",
        "ours ms",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        photo, t, o = r["photo"], r["thesis"], r["ours"]
        med = float(np.median(o.errors_px)) if o.errors_px else None
        mm = "-" if med is None else f"{med * photo.mm_per_px:.1f}"
        if photo.scale == "assumed" and med is not None:
            mm += "*"
        cells = [
            photo.name + (" (held out)" if photo.held_out else ""),
            r["protocol"],
            str(r["seeds"]),
            *(_num(t, a) for a in ("recall", "precision", "f1")),
            *(_num(o, a) for a in ("recall", "precision", "f1")),
            "-" if med is None else f"{med:.1f}",
            mm,
            f"{1000 * t.seconds:.0f}",
            f"{1000 * o.seconds:.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    f1 = {m: [r[m].f1 for r in rows] for m in METHODS}
    worse = sum(o < t - 1e-9 for o, t in zip(f1["ours"], f1["thesis"], strict=True))
    lines.append("")
    lines.append(
        f"Mean F1 over {len(rows)} rows: ours {np.mean(f1['ours']):.3f}, thesis "
        f"{np.mean(f1['thesis']):.3f}; ours < thesis on {worse} rows."
    )
    lines += split_means(rows)
    lines.append(
        f"Correct = within {tolerance:g} x the smaller footprint side of a true centre; "
        f"'x' = the method raised (F1 0); mm* = scale from an assumed product size."
    )
    if notes:
        lines.append("")
        lines.append("Errors raised (numbers in the messages replaced by N to group them):")
        lines += summarise(notes)
    return "\n".join(lines)


def split_means(rows: list[dict[str, Any]]) -> list[str]:
    """Mean F1 over the development photos (those the method was developed on, including any held
    out once and developed on since) and over the held-out photos (added afterwards, scored once);
    a kind with no rows is left out."""
    lines = []
    for label, held in (("development", False), ("held-out", True)):
        part = [r for r in rows if r["photo"].held_out == held]
        if not part:
            continue
        photos = {r["photo"].name: r["photo"] for r in part}
        ours = np.mean([r["ours"].f1 for r in part])
        thesis = np.mean([r["thesis"].f1 for r in part])
        was = sorted({p.held_out_until for p in photos.values() if p.held_out_until})
        since = (
            f"; {sum(1 for p in photos.values() if p.held_out_until)} of them held out until "
            f"{', '.join(was)}, developed on since"
            if was
            else ""
        )
        lines.append(
            f"Mean F1 over the {label} photos ({len(photos)} arrays, {len(part)} rows{since}): "
            f"ours {ours:.3f}, thesis {thesis:.3f}."
        )
    return lines


def summarise(notes: list[str]) -> list[str]:
    """One line per method and kind of error, with the rows it happened on."""
    groups: dict[tuple[str, str], list[str]] = {}
    for note in notes:
        where, error = note.split(": ", 1)
        name, protocol, method = where.split(" / ", 2)
        key = (method.split(" ")[0], re.sub(r"\d+(\.\d+)?", "N", error))
        groups.setdefault(key, []).append(f"{name} {protocol}")
    lines = []
    for (method, error), rows in sorted(groups.items()):
        by_photo: dict[str, list[str]] = {}
        for row in rows:
            name, protocol = row.split(" ")
            by_photo.setdefault(name, []).append(protocol)
        where = "; ".join(
            f"{n} ({'all' if len(ps) == len(PROTOCOLS) else ', '.join(ps)})"
            for n, ps in by_photo.items()
        )
        lines.append(f"- {method} on {len(rows)} rows, {where}: {error}")
    return lines


def _num(s: Score, attr: str) -> str:
    return "x" if s.error else f"{getattr(s, attr):.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--photo", action="append", help="only this photo (repeatable)")
    parser.add_argument("--protocol", action="append", choices=PROTOCOLS, help="only this protocol")
    parser.add_argument("--overlays", type=Path, help="write ours-vs-truth overlays to this folder")
    parser.add_argument(
        "--trials", type=int, default=3, help="click draws for the random protocol (default 3)"
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=TOLERANCE,
        help=f"correct within this x the smaller footprint side (default {TOLERANCE:g})",
    )
    parser.add_argument(
        "--depth",
        choices=DEPTH_MODES,
        default="zero",
        help="depth given with the RGB photographs: all zero (default) or flat at the top faces",
    )
    parser.add_argument(
        "--truth-overlays", type=Path, help="only draw the truth of each photo into this folder"
    )
    args = parser.parse_args(argv)
    names = photo_names()
    for n in args.photo or []:
        if n not in names:
            parser.error(f"--photo: unknown photo {n!r}; expected one of {', '.join(names)}")
    if args.truth_overlays is not None:
        args.truth_overlays.mkdir(parents=True, exist_ok=True)
        for n in args.photo or names:
            draw_truth(load_photo(n), args.truth_overlays / f"{n}.jpg")
        return 0
    start = time.perf_counter()
    rows, notes = benchmark(
        args.photo or names,
        args.protocol or list(PROTOCOLS),
        args.overlays,
        args.trials,
        args.depth,
        args.tolerance,
    )
    print(markdown(rows, notes))
    print(
        f"\n({time.perf_counter() - start:.0f} s; RGB photographs with {args.depth} depth, "
        f"{args.trials} draws for the random protocol, FOV {FOV_X_DEG:g} deg)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
