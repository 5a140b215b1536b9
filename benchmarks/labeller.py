"""Labeller benchmark: the real annotator in headless Chromium, labelling a sequence of rendered
trays with the least effort the UI allows, fixing every wrong suggestion until all labels are within
2 cm of the truth, counting clicks, drags and key presses, and turning them into time with the
keystroke-level model (KLM; Card, Moran and Newell 1980).

The trays: three products (soup cans, soap bars, boxes), each seen `--trays / 3` times in turn
(cans, soap, boxes, cans, ...), in varied poses (the whole array shifted and turned, each product
jittered), with products missing on every tray but the first of each product, and one hex-packed
tray of cans. Every tray is rendered by `pickgrid.sim` and uploaded through the API as the robot
would, after the labeller submitted the one before (the page opens it by itself).

The labeller is an oracle: it knows where every product is (the simulator's truth) and does the
least the UI lets it do. Conditions:

- hand: the grid tool switched off; click every product, Enter. (The switch is the condition's
  setup, as the thesis study's baseline had no tools: it is made through the page's test hook and
  not counted. The UI does not remember grid mode from scan to scan, so a real labeller would press
  `G` once more per tray.)
- grid: the documented few-click path: three seeds (two neighbours in one row, one in the next),
  then fixes, `a` (accept all), Enter.
- arrival: suggestions on arrival: the first tray of each product as in "grid" (so the product has
  accepted labels), every later tray: review what is offered, fixes, `a` (accepts all but the
  low-confidence suggestions; Ctrl+a instead when right low-confidence ones must be taken too),
  Enter (and Enter once more, "submit as is", when wrong low-confidence ones were left).

Each condition labels its own products: in hand and grid every tray is uploaded under a product of
its own (same size), so pickgrid has no earlier labels to offer and these conditions are the tool as
it was before suggestions on arrival; in arrival the trays of a product share it.

Fixes, each chosen afresh from the labels the page shows, labels matched one-to-one to products
(Hungarian, top-face distance): a product with no label within reach (0.6 of the smaller product
pitch) gets a click (add; in grid mode that seed refreshes the suggestions, so adds go first); a label
with no product gets selected by a click and rejected (`x`, suggestions) or deleted (`Delete`); a
label within reach but more than 2 cm off is dragged onto its product. The tray is done when every
product has exactly one accepted label within 2 cm, checked again after submit through the API.
Only positions are judged, not the pick yaw.

KLM: P (point) 1.1 s, B (press or release a button) 0.1 s, so a click is P + BB = 1.3 s and a drag
is P + B + P + B = 2.4 s (point at the label, press, point at the product, release); K (key) 0.28 s
(average typist); M (mental preparation) 1.35 s. Placement of M: before each click that locates a
product (a hand label, a seed, an added product), before each fix (a select-and-reject is one fix:
one M for the click and the key), once for the review of the suggestions (before `a`), once more
before taking low-confidence ones too (Ctrl+a) or submitting without them, and before Enter. No homing (H): one
hand on the mouse, one on the keys. System response time (R) is not modelled (measured wall
seconds per tray are in the JSON). KLM time is a model of an expert without errors, not a human
study: it does not charge for visual search over the suggestions beyond one M for the review.

    .venv/bin/python benchmarks/labeller.py                  # 12 trays x 3 conditions, a few minutes
    .venv/bin/python benchmarks/labeller.py --trays 6 --json /tmp/labeller.json
    .venv/bin/python benchmarks/labeller.py --conditions hand grid
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np
from playwright.sync_api import TimeoutError as PageTimeout
from playwright.sync_api import sync_playwright
from scipy.optimize import linear_sum_assignment

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "backend"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from tests.served import CHROMIUM, CHROMIUM_ARGS, serve_process  # noqa: E402

from pickgrid.sim.tray import (  # noqa: E402
    REPEAT_PRODUCTS,
    TrayScan,
    TraySpec,
    render_tray_scan,
)

TOLERANCE_M = 0.02  # metres: a label is right within this of its product's top-face centre
REACH = 0.6  # of the smaller product pitch: a label this near a product is moved, not replaced
HIGH_CONFIDENCE = 0.6  # score from which `a` takes a suggestion on arrival at the first press
MAX_FIXES = 40  # per tray: an oracle that needs more is stuck, and the tray counts as failed
EDGE_PX = 40  # products keep their top-face centre this far inside the image
CONDITIONS = ("hand", "grid", "arrival")

# KLM operators, seconds (Card, Moran and Newell 1980)
KLM_P = 1.1  # point with the mouse
KLM_B = 0.1  # press or release the mouse button
KLM_K = 0.28  # key press, average typist
KLM_M = 1.35  # mental preparation
KLM_CLICK = KLM_P + 2 * KLM_B  # 1.3 s
KLM_DRAG = 2 * KLM_P + 2 * KLM_B  # 2.4 s: point, press, point, release

THESIS_APM = {"baseline (by hand)": 17.69, "grid inference": 5.96, "auto-orientation": 9.24}

SETTLED = "window.pickgridTest?.settled() === true"
ADMIN_TOKEN = "labeller-benchmark-admin"

PRODUCTS: dict[str, TraySpec] = REPEAT_PRODUCTS


# -- the trays ------------------------------------------------------------------------------------


@dataclass
class TrayPlan:
    """One tray of the sequence: which product, its k-th tray, and the rendered scan."""

    number: int
    product: str
    repeat: int  # 0 for the product's first tray
    scan: TrayScan

    def describe(self) -> str:
        s = self.scan.spec
        return (
            f"{self.product} #{self.repeat + 1}: {s.packing}, yaw {np.rad2deg(s.yaw):.0f} deg, "
            f"shift ({1000 * s.offset[0]:.0f}, {1000 * s.offset[1]:.0f}) mm, "
            f"{len(s.missing)} missing"
        )


def tray_pose(
    spec: TraySpec, repeat: int, hex_: bool, rng: np.random.Generator, hard: bool = False
) -> TraySpec:
    """A pose for a product's `repeat`-th tray: the first straight and full, later ones turned
    anywhere, shifted by up to 4 cm, with 1-3 products missing; hex adds a row, shifted by half.
    `hard` (later trays only): products jittered by 5 mm and 0.3 rad, camera tilted up to 0.2 rad,
    20-40% of the depth missing, image noise 8."""
    hard = hard and repeat > 0
    rows = spec.rows + (1 if hex_ else 0)
    cells = [(i, j) for i in range(rows) for j in range(spec.cols)]
    k = 0 if repeat == 0 else int(rng.integers(1, 4))
    missing = tuple(cells[m] for m in sorted(rng.choice(len(cells), k, replace=False)))
    return replace(
        spec,
        rows=rows,
        packing="hex" if hex_ else "rect",
        yaw=0.08 if repeat == 0 else float(rng.uniform(-np.pi, np.pi)),
        offset=(0.0, 0.0) if repeat == 0 else tuple(float(x) for x in rng.uniform(-0.04, 0.04, 2)),
        missing=missing,
        camera_height=0.8,
        camera_tilt=float(rng.uniform(0.0, 0.2 if hard else 0.06)),
        jitter=0.005 if hard else 0.002,
        yaw_jitter=0.3 if hard else 0.05,
        hole_fraction=float(rng.uniform(0.2, 0.4)) if hard else 0.0,
        image_noise=8.0 if hard else 2.0,
        seed=int(rng.integers(0, 2**31)),
    )


def in_view(scan: TrayScan) -> bool:
    H, W = scan.rgb.shape[:2]
    px = np.array([p.pixel for p in scan.products])
    return bool(
        np.all(px >= EDGE_PX) and np.all(px[:, 0] <= W - 1 - EDGE_PX)
        and np.all(px[:, 1] <= H - 1 - EDGE_PX)
    )  # fmt: skip


def tray_sequence(
    n: int, seed: int = 0, products: tuple[str, ...] = tuple(PRODUCTS), hard: bool = False
) -> list[TrayPlan]:
    """`n` trays taking `products` in turn; the last can tray of the sequence is hex-packed (when
    a product has more than one tray). Poses are redrawn until every product is well in view."""
    rng = np.random.default_rng(seed)
    names = [products[k % len(products)] for k in range(n)]
    counts = {name: names.count(name) for name in products}
    hex_product = "cans" if "cans" in products else products[0]
    plans: list[TrayPlan] = []
    seen: dict[str, int] = {}
    for number, name in enumerate(names):
        repeat = seen.get(name, 0)
        seen[name] = repeat + 1
        hex_ = name == hex_product and repeat == counts[name] - 1 and repeat > 0
        for _ in range(50):
            scan = render_tray_scan(tray_pose(PRODUCTS[name], repeat, hex_, rng, hard))
            if in_view(scan):
                break
        else:
            raise RuntimeError(f"no pose of {name} keeps every product in view")
        plans.append(TrayPlan(number, name, repeat, scan))
    return plans


def png(image: np.ndarray) -> bytes:
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


# -- the server -----------------------------------------------------------------------------------


@dataclass
class Server:
    """A running pickgrid (its address and an admin client); tests' LiveServer fits too."""

    url: str
    admin: httpx.Client


@contextlib.contextmanager
def serve(workdir: Path) -> Iterator[Server]:
    """`pickgrid serve` (tests/served.py) on a free port with its own data dir and SQLite."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PICKGRID_")}
    env |= {"PICKGRID_DATA_DIR": str(workdir / "data"), "PICKGRID_ADMIN_TOKEN": ADMIN_TOKEN}
    with serve_process(env, log=workdir / "server.log") as served:
        headers = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
        with httpx.Client(base_url=served.url, headers=headers, timeout=30) as admin:
            yield Server(served.url, admin)


def _ok(r: httpx.Response, status: int = 200) -> Any:
    if r.status_code != status:
        raise RuntimeError(f"{r.request.method} {r.request.url.path}: {r.status_code} {r.text}")
    return r.json() if r.content else None


def new_labeller(server: Server, name: str) -> str:
    body = {"name": f"{name}-{uuid.uuid4().hex[:6]}", "role": "labeller"}
    return _ok(server.admin.post("/api/tokens", json=body), 201)["token"]


def new_product(server: Server, plan: TrayPlan, tag: str) -> int:
    s = plan.scan.spec
    body = {
        "name": f"{plan.product} ({tag})",
        "width": s.width,
        "length": s.width if s.shape == "cylinder" else s.length,
        "height": s.height,
    }
    return _ok(server.admin.post("/api/products", json=body), 201)["id"]


def upload(server: Server, plan: TrayPlan, product_id: int) -> int:
    """Upload the tray's scan (RGB and depth) as the robot would; the scan's id."""
    scan = plan.scan
    meta = {"camera": scan.camera.to_dict(), "kind": "pick", "product_id": product_id}
    files = {
        "rgb": ("rgb.png", io.BytesIO(png(scan.rgb)), "image/png"),
        "depth": ("depth.png", io.BytesIO(png(scan.depth_raw.astype(np.uint16))), "image/png"),
    }
    r = server.admin.post("/api/scans", files=files, data={"meta": json.dumps(meta)})
    return _ok(r, 201)["id"]


# -- matching labels to the truth -----------------------------------------------------------------


def top_face_points(scan: TrayScan, uv: np.ndarray) -> np.ndarray:
    """(N, 2) world xy metres where the rays through pixels `uv` (N, 2) meet the top-face plane."""
    if len(uv) == 0:
        return np.zeros((0, 2))
    origin, dirs = scan.camera.rays_world(np.asarray(uv, dtype=float))
    t = (scan.spec.height - origin[2]) / dirs[:, 2]
    return (origin[None, :] + t[:, None] * dirs)[:, :2]


@dataclass
class Fix:
    """One correction: add a label at a product, remove a label, or move a label onto a product."""

    kind: str  # "add", "remove", "move"
    at: tuple[float, float]  # pixel of the label (remove, move) or of the product (add)
    to: tuple[float, float] | None = None  # move: the product's pixel
    label_id: int | None = None
    status: str | None = None  # the label's status (remove, move)


def pitch_of(spec: TraySpec) -> float:
    return float(min(spec.spacing))


def assess(scan: TrayScan, labels: list[dict]) -> tuple[list[Fix], dict[str, Any]]:
    """The fixes `labels` (accepted and suggested, as the page has them) still need, adds first,
    then removals, then moves; and a summary (right, wrong, missing, worst error in metres)."""
    live = [lab for lab in labels if lab["status"] in ("accepted", "suggested")]
    truth = np.array([p.centre_world[:2] for p in scan.products])
    pixels = [(float(p.pixel[0]), float(p.pixel[1])) for p in scan.products]
    points = top_face_points(scan, np.array([[lab["u"], lab["v"]] for lab in live]).reshape(-1, 2))
    reach = REACH * pitch_of(scan.spec)
    pairs: dict[int, tuple[int, float]] = {}  # label number -> (product number, error)
    if live:
        dist = np.linalg.norm(points[:, None] - truth[None], axis=2)
        cost = np.where(dist <= reach, dist, 1e3)
        for a, b in zip(*linear_sum_assignment(cost), strict=True):
            if dist[a, b] <= reach:
                pairs[int(a)] = (int(b), float(dist[a, b]))
    covered = {b for b, _ in pairs.values()}
    adds = [Fix("add", pixels[b]) for b in range(len(truth)) if b not in covered]
    removes, moves = [], []
    for a, lab in enumerate(live):
        uv = (float(lab["u"]), float(lab["v"]))
        if a not in pairs:
            removes.append(Fix("remove", uv, label_id=lab["id"], status=lab["status"]))
        elif pairs[a][1] > TOLERANCE_M:
            move = Fix("move", uv, pixels[pairs[a][0]], label_id=lab["id"], status=lab["status"])
            moves.append(move)
    errors = [e for _, e in pairs.values()]
    summary = {
        "right": sum(e <= TOLERANCE_M for e in errors),
        "wrong": len(removes) + len(moves),
        "missing": len(adds),
        "worst_mm": round(1000 * max(errors), 1) if errors else None,
    }
    return adds + removes + moves, summary


def judge_accepted(scan: TrayScan, labels: list[dict]) -> tuple[bool, float | None]:
    """Every product has exactly one accepted pick label within 2 cm, and there are no others:
    (all right, worst error in metres)."""
    accepted = [lab for lab in labels if lab["status"] == "accepted" and lab["kind"] == "pick"]
    if len(accepted) != len(scan.products):
        return False, None
    truth = np.array([p.centre_world[:2] for p in scan.products])
    points = top_face_points(scan, np.array([[lab["u"], lab["v"]] for lab in accepted]))
    dist = np.linalg.norm(points[:, None] - truth[None], axis=2)
    a, b = linear_sum_assignment(dist)
    worst = float(dist[a, b].max())
    return worst <= TOLERANCE_M, worst


# -- the labeller at the page ---------------------------------------------------------------------


@dataclass
class Effort:
    """What one tray cost: counted operators and the log of what was done."""

    clicks: int = 0
    drags: int = 0
    keys: int = 0
    mental: int = 0
    fixes: int = 0
    log: list[str] = field(default_factory=list)

    @property
    def actions(self) -> int:
        return self.clicks + self.drags + self.keys

    @property
    def klm_seconds(self) -> float:
        return (
            self.clicks * KLM_CLICK + self.drags * KLM_DRAG + self.keys * KLM_K
            + self.mental * KLM_M
        )  # fmt: skip


class Annotator:
    """The labeller's hands on the page: every click, drag and key press is counted in `effort`
    and waited for until the page has answered it (waiting is not counted)."""

    def __init__(self, page: Any) -> None:
        self.page = page
        self.effort = Effort()

    def think(self, why: str) -> None:
        self.effort.mental += 1
        self.effort.log.append(f"M({why})")

    def click(self, u: float, v: float) -> None:
        p = self._client(u, v)
        self.page.mouse.click(p["x"], p["y"])
        self.effort.clicks += 1
        self.effort.log.append(f"click({u:.0f},{v:.0f})")
        self.settle()

    def drag(self, a: tuple[float, float], b: tuple[float, float]) -> None:
        pa, pb = self._client(*a), self._client(*b)
        mouse = self.page.mouse
        mouse.move(pa["x"], pa["y"])
        mouse.down()
        mouse.move((pa["x"] + pb["x"]) / 2, (pa["y"] + pb["y"]) / 2, steps=4)
        mouse.move(pb["x"], pb["y"], steps=4)
        mouse.up()
        self.effort.drags += 1
        self.effort.log.append(f"drag({a[0]:.0f},{a[1]:.0f}->{b[0]:.0f},{b[1]:.0f})")
        self.settle()

    def press(self, key: str) -> None:
        """A key, or a chord ("Control+a": two keys, as KLM counts a shifted keystroke)."""
        self.page.keyboard.press(key)
        self.effort.keys += 1 + key.count("+")
        self.effort.log.append(f"key({key})")
        self.settle()

    def settle(self, timeout: float = 60_000) -> None:
        self.page.wait_for_function(SETTLED, timeout=timeout)

    def labels(self) -> list[dict]:
        return self.page.evaluate("window.pickgridTest.labels()")

    def suggestions(self) -> list[dict]:
        """The suggested labels with their source, score and low-confidence mark."""
        return self.page.evaluate("window.pickgridTest.suggestions()")

    def selection(self) -> list[int]:
        return self.page.evaluate("window.pickgridTest.selection()")

    def hook(self, expression: str) -> Any:
        """Ask the page's test hook (not a labeller action)."""
        return self.page.evaluate(expression)

    def _client(self, u: float, v: float) -> dict[str, float]:
        return self.page.evaluate("([u, v]) => window.pickgridTest.imageToClient(u, v)", [u, v])


def apply_fix(lab: Annotator, fix: Fix) -> None:
    """One fix, with the one M it takes."""
    lab.think(fix.kind)
    lab.effort.fixes += 1
    if fix.kind == "add":
        lab.click(*fix.at)
    elif fix.kind == "move":
        lab.drag(fix.at, fix.to)  # type: ignore[arg-type]
    else:
        lab.click(*fix.at)  # selects it
        if lab.selection() != [fix.label_id]:
            lab.effort.log.append(f"(selected {lab.selection()}, wanted {fix.label_id})")
        lab.press("x" if fix.status == "suggested" else "Delete")


class Stuck(RuntimeError):
    """The oracle's fixes do not converge: the tray is submitted as it is and counted wrong."""


def low_confidence(lab: Annotator) -> set[int]:
    """Ids of the suggested labels the page marks as low confidence (offers scored below 0.6)."""
    return {s["id"] for s in lab.suggestions() if s.get("low")}


def fix_until_right(lab: Annotator, scan: TrayScan, leave_low: bool = False) -> dict[str, Any]:
    """Apply fixes one at a time, re-reading the page after each, until none is left; the
    assessment of the page's labels before the first fix. With `leave_low`, wrong low-confidence
    suggestions are left alone while no right one is among them (the first `a` leaves them all,
    and submitting "as is" costs one key where rejecting costs a click and a key each)."""
    fixes, first = assess(scan, lab.labels())
    for _ in range(MAX_FIXES):
        todo = fixes
        if leave_low and fixes:
            low = low_confidence(lab)
            wrong_low = {f.label_id for f in fixes if f.label_id in low and f.kind == "remove"}
            if not low - wrong_low:  # no right low-confidence one: leave the wrong ones
                todo = [f for f in fixes if f.label_id not in wrong_low]
        if not todo:
            return first
        apply_fix(lab, todo[0])
        fixes, _ = assess(scan, lab.labels())
    raise Stuck(f"still {len(fixes)} fixes to make after {MAX_FIXES}: {fixes[:3]}")


def seed_cells(scan: TrayScan) -> list[tuple[float, float]]:
    """Pixels of three seeds: two neighbours in one row, and the product below (or above) the
    first, the earliest such triple in reading order."""
    at = {tuple(p.index): (float(p.pixel[0]), float(p.pixel[1])) for p in scan.products}
    for i, j in sorted(at):
        if (i, j + 1) not in at:
            continue
        for third in ((i + 1, j), (i - 1, j), (i + 1, j + 1), (i - 1, j + 1)):
            if third in at:
                return [at[(i, j)], at[(i, j + 1)], at[third]]
    raise RuntimeError("no two neighbours in a row with a third beside them")


# -- the conditions -------------------------------------------------------------------------------


def label_by_hand(lab: Annotator, plan: TrayPlan) -> None:
    """Grid tool off (setup, not counted); click every product."""
    if lab.hook("window.pickgridTest.grid().enabled"):
        lab.hook("window.pickgridTest.dispatch('grid.mode')")
        lab.settle()
    for p in plan.scan.products:
        lab.think("locate product")
        lab.click(float(p.pixel[0]), float(p.pixel[1]))


def review_and_accept(lab: Annotator, scan: TrayScan, on_arrival: bool = False) -> dict[str, Any]:
    """Review what is offered (one M), fix what is wrong, accept the rest: `a` takes every
    suggestion but those of low confidence; when right low-confidence ones are left, Ctrl+a takes
    everything instead (one M more: they were checked). On arrival, wrong low-confidence ones are
    left for the first `a` to leave (see fix_until_right)."""
    if any(x["status"] == "suggested" for x in lab.labels()):
        lab.think("review suggestions")
    before = fix_until_right(lab, scan, leave_low=on_arrival)
    suggested = {x["id"] for x in lab.labels() if x["status"] == "suggested"}
    if not suggested:
        return before
    low = low_confidence(lab)
    wrong = {f.label_id for f in assess(scan, lab.labels())[0]}
    if low and not low <= wrong:  # right low-confidence ones: take everything
        lab.think("take the low-confidence ones too")
        lab.press("Control+a")
    else:
        lab.press("a")
    return before


def label_with_grid(lab: Annotator, plan: TrayPlan) -> dict[str, Any]:
    for u, v in seed_cells(plan.scan):
        lab.think("locate seed")
        lab.click(u, v)
    return review_and_accept(lab, plan.scan)


def label_on_arrival(lab: Annotator, plan: TrayPlan) -> dict[str, Any]:
    if plan.repeat == 0:
        return label_with_grid(lab, plan)
    return review_and_accept(lab, plan.scan, on_arrival=True)


@dataclass
class TrayResult:
    condition: str
    tray: int
    product: str
    repeat: int
    pose: str
    scan_id: int
    labels: int
    clicks: int
    drags: int
    keys: int
    mental: int
    fixes: int
    actions: int
    klm_seconds: float
    wall_seconds: float
    ok: bool
    worst_mm: float | None
    offered: dict[str, Any]  # the page's labels assessed before any fix (after the seeds in grid)
    arrival: dict[str, Any]  # suggestions on arrival as the page had them: status, offers, low
    page_errors: list[str]  # uncaught script errors of the page while on this tray
    log: list[str]


def offered_on_arrival(scan: TrayScan, arrival: dict[str, Any]) -> dict[str, Any]:
    """What was offered on arrival: status, offers, low-confidence ones, and the high-confidence
    ones more than 2 cm from every product (top-face distance)."""
    offers = arrival["offers"]
    high = np.array([[o["u"], o["v"]] for o in offers if o["score"] >= HIGH_CONFIDENCE])
    truth = np.array([p.centre_world[:2] for p in scan.products])
    points = top_face_points(scan, high.reshape(-1, 2))
    nearest = np.linalg.norm(points[:, None] - truth[None], axis=2).min(axis=1)
    return {
        "status": arrival["status"],
        "offers": len(offers),
        "low": len(offers) - len(high),
        "high_off": int(np.sum(nearest > TOLERANCE_M)),
    }


class Session:
    """One condition's labeller at one browser page, taking the trays one after another."""

    def __init__(
        self, browser: Any, server: Server, condition: str, shots: Path | None = None
    ) -> None:
        self.browser, self.server, self.condition = browser, server, condition
        self.shots = shots  # a screenshot per tray just before submit goes here
        self.token = new_labeller(server, condition)
        self.page: Any = None
        self.products: dict[str, int] = {}
        self.errors: list[str] = []  # uncaught errors of the page's scripts

    def product_for(self, plan: TrayPlan) -> int:
        if self.condition != "arrival":  # a product of its own: nothing earlier to offer
            return new_product(self.server, plan, f"{self.condition} tray {plan.number}")
        if plan.product not in self.products:
            self.products[plan.product] = new_product(self.server, plan, "arrival")
        return self.products[plan.product]

    def open(self, scan_id: int) -> None:
        """Show scan `scan_id`: the first opens the page (the queue gives it), later ones arrive
        by themselves after the previous submit left the page without a scan."""
        shown = f"window.pickgridTest?.scanId() === {scan_id} && window.pickgridTest.settled()"
        if self.page is None:
            context = self.browser.new_context(viewport={"width": 1400, "height": 860})
            self.page = context.new_page()
            self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
            self.page.goto(f"{self.server.url}/?token={self.token}")
        try:
            self.page.wait_for_function(shown, timeout=30_000)
        except PageTimeout:  # the live event was missed: ask the queue (not a labeller action)
            self.page.evaluate("window.pickgridTest.dispatch('scan.skip')")
            self.page.wait_for_function(shown, timeout=30_000)

    def wait_offered(self) -> None:
        """Until the page has the scan's suggestions on arrival (ready or none) and shows them."""
        done = (
            "(() => { const a = window.pickgridTest.arrival(); return a !== null && "
            "(a.status === 'ready' || a.status === 'none') && window.pickgridTest.settled(); })()"
        )
        self.page.wait_for_function(done, timeout=60_000)

    def label(self, plan: TrayPlan) -> TrayResult:
        scan_id = upload(self.server, plan, self.product_for(plan))
        errors_before = len(self.errors)
        self.open(scan_id)
        self.wait_offered()  # in hand and grid: none (the product has nothing earlier)
        arrival = offered_on_arrival(plan.scan, self.page.evaluate("window.pickgridTest.arrival()"))
        lab = Annotator(self.page)
        started = time.perf_counter()
        offered: dict[str, Any] = {}
        try:
            if self.condition == "hand":
                label_by_hand(lab, plan)
            elif self.condition == "grid":
                offered = label_with_grid(lab, plan)
            else:
                offered = label_on_arrival(lab, plan)
        except Stuck as exc:
            lab.effort.log.append(f"STUCK: {exc}")
        right_before_submit, _ = judge_accepted(plan.scan, lab.labels())
        if self.shots is not None:
            self.shots.mkdir(parents=True, exist_ok=True)
            self.page.screenshot(path=str(self.shots / f"{self.condition}-{plan.number:02d}.png"))
        lab.think("submit")
        lab.press("Enter")
        if self.page.evaluate("document.querySelector('#submit-dialog').hidden === false"):
            lab.think("submit as is")  # wrong low-confidence suggestions left: not sent
            lab.press("Enter")
        self.page.wait_for_function("window.pickgridTest.scanId() === null", timeout=30_000)
        lab.settle()
        wall = time.perf_counter() - started
        scan = _ok(self.server.admin.get(f"/api/scans/{scan_id}"))
        labels = _ok(self.server.admin.get(f"/api/scans/{scan_id}/labels"))
        ok, worst = judge_accepted(plan.scan, labels)
        e = lab.effort
        return TrayResult(
            condition=self.condition, tray=plan.number, product=plan.product,
            repeat=plan.repeat, pose=plan.describe(), scan_id=scan_id,
            labels=len(plan.scan.products), clicks=e.clicks, drags=e.drags, keys=e.keys,
            mental=e.mental, fixes=e.fixes, actions=e.actions,
            klm_seconds=round(e.klm_seconds, 2), wall_seconds=round(wall, 2),
            ok=ok and right_before_submit and scan.get("job") is not None,
            worst_mm=None if worst is None else round(1000 * worst, 1),
            offered=offered, arrival=arrival, page_errors=self.errors[errors_before:], log=e.log,
        )  # fmt: skip

    def close(self) -> None:
        if self.page is not None:
            self.page.context.close()


def run_condition(
    browser: Any, server: Server, condition: str, plans: list[TrayPlan], shots: Path | None = None
) -> list[TrayResult]:
    session = Session(browser, server, condition, shots)
    try:
        return [session.label(plan) for plan in plans]
    finally:
        session.close()


# -- the report -----------------------------------------------------------------------------------


def per_minute(labels: int, seconds: float) -> float:
    return 60.0 * labels / seconds if seconds > 0 else float("nan")


def row(name: str, results: list[TrayResult]) -> str:
    labels = sum(r.labels for r in results)
    clicks, drags, keys = (sum(getattr(r, k) for r in results) for k in ("clicks", "drags", "keys"))
    seconds = sum(r.klm_seconds for r in results)
    ok = sum(r.ok for r in results)
    return (
        f"| {name} | {len(results)} | {labels} | {clicks} / {drags} / {keys} | "
        f"{clicks + drags + keys} | {seconds:.1f} | {per_minute(labels, seconds):.1f} | "
        f"{ok}/{len(results)} |"
    )


def table(results: dict[str, list[TrayResult]]) -> str:
    lines = [
        "| condition | trays | labels | clicks / drags / keys | actions | KLM s | labels/min | "
        "trays right |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for condition, rs in results.items():
        lines.append(row(condition, rs))
        if condition == "arrival" and any(r.repeat > 0 for r in rs):
            lines.append(row("arrival: repeat trays only", [r for r in rs if r.repeat > 0]))
    return "\n".join(lines)


def repeat_summary(results: dict[str, list[TrayResult]]) -> str:
    """Repeat trays under arrival: their actions when nothing was wrong, and labels per minute
    against hand labelling of the same trays."""
    arrival = [r for r in results.get("arrival", []) if r.repeat > 0]
    if not arrival:
        return ""
    clean = [r for r in arrival if r.fixes == 0]
    sure = [r for r in clean if r.arrival.get("low", 0) == 0]
    unsure = [r for r in clean if r.arrival.get("low", 0) > 0]

    def actions(rs: list[TrayResult]) -> str:
        return f"{len(rs)}, actions {', '.join(str(r.actions) for r in rs) or '-'}"

    lines = [
        f"Repeat trays (arrival, 2nd and later of a product): {len(arrival)}; needing no fix: "
        f"{len(clean)} (every offer confident: {actions(sure)}; with right low-confidence offers "
        f"taken by Ctrl+a: {actions(unsure)}); goal <= 2 actions when nothing is wrong."
    ]
    high = sum(r.arrival.get("offers", 0) - r.arrival.get("low", 0) for r in arrival)
    off = sum(r.arrival.get("high_off", 0) for r in arrival)
    lines.append(f"High-confidence offers: {high}, more than 2 cm from every product: {off}.")
    hand = {r.tray: r for r in results.get("hand", [])}
    same = [hand[r.tray] for r in arrival if r.tray in hand]
    if same:
        rate_a = per_minute(sum(r.labels for r in arrival), sum(r.klm_seconds for r in arrival))
        rate_h = per_minute(sum(r.labels for r in same), sum(r.klm_seconds for r in same))
        lines.append(
            f"Labels per minute on those trays: arrival {rate_a:.1f}, hand {rate_h:.1f}: "
            f"{rate_a / rate_h:.1f}x (goal >= 3x)."
        )
    return "\n".join(lines)


def detail(results: dict[str, list[TrayResult]]) -> str:
    lines = []
    for rs in results.values():
        for r in rs:
            mark = ("" if r.ok else "  ** NOT RIGHT **") + (
                f"  page errors: {r.page_errors}" if r.page_errors else ""
            )
            lines.append(
                f"{r.condition:8s} tray {r.tray:2d} {r.pose:55s} {r.labels:2d} labels "
                f"{r.actions:2d} actions ({r.fixes} fixes) {r.klm_seconds:5.1f} s{mark}"
            )
    return "\n".join(lines)


def launch_browser(pw: Any) -> Any:
    if not Path(CHROMIUM).exists():
        raise SystemExit(
            f"{CHROMIUM} is missing: apt-get install chromium (or set PICKGRID_CHROMIUM)"
        )
    return pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trays", type=int, default=12, help="trays in the sequence (>= 12)")
    parser.add_argument("--conditions", nargs="+", choices=CONDITIONS, default=list(CONDITIONS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the per-tray detail here")
    parser.add_argument(
        "--hard",
        action="store_true",
        help="later trays: 5 mm and 0.3 rad jitter, tilt up to 0.2 rad, 20-40%% depth holes, noise 8",
    )
    parser.add_argument("--screenshots", type=Path, help="a PNG per tray before submit, here")
    parser.add_argument("--quiet", action="store_true", help="no per-tray lines")
    args = parser.parse_args()

    started = time.perf_counter()
    plans = tray_sequence(args.trays, args.seed, hard=args.hard)
    results: dict[str, list[TrayResult]] = {}
    with (
        tempfile.TemporaryDirectory(prefix="pickgrid-labeller-") as tmp,
        serve(Path(tmp)) as server,
        sync_playwright() as pw,
    ):
        browser = launch_browser(pw)
        try:
            for condition in args.conditions:
                results[condition] = run_condition(
                    browser, server, condition, plans, args.screenshots
                )
                if not args.quiet:
                    print(detail({condition: results[condition]}), flush=True)
        finally:
            browser.close()
    print()
    print(table(results))
    summary = repeat_summary(results)
    if summary:
        print("\n" + summary)
    print(
        f"\nKLM: click {KLM_CLICK:.1f} s (P {KLM_P} + press/release {2 * KLM_B:.1f}), drag "
        f"{KLM_DRAG:.1f} s (P + B + P + B), key {KLM_K} s, M {KLM_M} s; {len(plans)} trays, "
        f"seed {args.seed}{'; hard poses' if args.hard else ''}; wall {time.perf_counter() - started:.0f} s, load average "
        f"{os.getloadavg()[0]:.1f}"
    )
    print(
        "Thesis study (4 participants, 10-minute trials, successful annotations per minute): "
        + ", ".join(f"{k} {v}" for k, v in THESIS_APM.items())
    )
    if args.json:
        out = {
            "trays": [plan.describe() for plan in plans],
            "klm": {"P": KLM_P, "B": KLM_B, "K": KLM_K, "M": KLM_M},
            "results": {c: [asdict(r) for r in rs] for c, rs in results.items()},
        }
        args.json.write_text(json.dumps(out, indent=1))
        print(f"per-tray detail: {args.json}")


if __name__ == "__main__":
    main()
