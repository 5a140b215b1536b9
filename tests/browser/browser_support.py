"""Helpers of the browser tests: simulated trays uploaded through the API, a labeller whose clicks
and key presses are counted, and comparisons of the server's labels with the ground truth."""

from __future__ import annotations

import io
import json
import sys
from dataclasses import dataclass, field

import numpy as np

from pickgrid.sim.tray import TrayScan, TraySpec, render_tray_scan
from tests.api.scanfactory import png

# The page's test hook (frontend/js/testhook.js): every change answered and rendered; a scan shown too.
SETTLED = "window.pickgridTest?.settled() === true"
SHOWN_AND_SETTLED = "window.pickgridTest?.scanId() != null && window.pickgridTest.settled()"


@dataclass
class UploadedTray:
    scan_id: int
    product_id: int
    truth: TrayScan


def modelled_product(server) -> int:
    """A product with an object-scan model (so it has a ring view), from the in-hand simulator."""
    from pickgrid.sim.inhand import make_product, render_object_scan

    scan = render_object_scan(make_product("cylinder", "label", seed=4), n_views=8, seed=4)
    w, length, h = scan.product.size
    r = server.admin.post(
        "/api/products", json={"name": "soup can", "width": w, "length": length, "height": h}
    )
    assert r.status_code == 201, r.text
    product_id = r.json()["id"]
    files = {}
    for i, (rgb, depth, _) in enumerate(scan.views):
        files[f"rgb_{i}"] = (f"rgb_{i}.png", png(rgb), "image/png")
        files[f"depth_{i}"] = (f"depth_{i}.png", png(depth), "image/png")
    meta = {
        "camera": scan.camera.to_dict(),
        "views": [{"T_world_gripper": p.tolist()} for _, _, p in scan.views],
    }
    r = server.admin.post(
        f"/api/products/{product_id}/model", data={"meta": json.dumps(meta)}, files=files
    )
    assert r.status_code == 201, r.text
    return product_id


def upload_tray(
    server,
    spec: TraySpec | None = None,
    cell: str = "cell-A",
    product_id: int | None = None,
    with_depth: bool = True,
) -> UploadedTray:
    """Render a simulated tray, create its product (unless given) and upload the scan as admin
    (without its depth image, as an RGB-only camera would, when `with_depth` is False)."""
    tray = render_tray_scan(spec or TraySpec(rows=3, cols=4, seed=1))
    s = tray.spec
    if product_id is None:
        body = {
            "name": f"{s.shape} {s.width * 1000:.0f} mm",
            "width": s.width,
            "length": s.length,
            "height": s.height,
        }
        r = server.admin.post("/api/products", json=body)
        assert r.status_code == 201, r.text
        product_id = r.json()["id"]
    meta = {"camera": tray.camera.to_dict(), "kind": "pick", "product_id": product_id, "cell": cell}
    files = {"rgb": ("rgb.png", io.BytesIO(png(tray.rgb)), "image/png")}
    if with_depth:
        depth = png(tray.depth_raw.astype(np.uint16))
        files["depth"] = ("depth.png", io.BytesIO(depth), "image/png")
    r = server.admin.post("/api/scans", files=files, data={"meta": json.dumps(meta)})
    assert r.status_code == 201, r.text
    return UploadedTray(scan_id=r.json()["id"], product_id=product_id, truth=tray)


@dataclass
class Labeller:
    """A labeller at the browser: every click and key press goes through here and is counted."""

    page: object
    actions: int = 0
    log: list[str] = field(default_factory=list)

    def click_pixel(self, u: float, v: float, **kw) -> None:
        p = self.page.evaluate("([u, v]) => window.pickgridTest.imageToClient(u, v)", [u, v])
        self.page.mouse.click(p["x"], p["y"], **kw)
        self._count(f"click ({u:.0f}, {v:.0f})")

    def drag_pixels(
        self, a: tuple[float, float], b: tuple[float, float], modifiers: tuple[str, ...] = ()
    ) -> None:
        pa = self.page.evaluate("([u, v]) => window.pickgridTest.imageToClient(u, v)", list(a))
        pb = self.page.evaluate("([u, v]) => window.pickgridTest.imageToClient(u, v)", list(b))
        for m in modifiers:
            self.page.keyboard.down(m)
        self.page.mouse.move(pa["x"], pa["y"])
        self.page.mouse.down()
        self.page.mouse.move((pa["x"] + pb["x"]) / 2, (pa["y"] + pb["y"]) / 2, steps=4)
        self.page.mouse.move(pb["x"], pb["y"], steps=4)
        self.page.mouse.up()
        for m in reversed(modifiers):
            self.page.keyboard.up(m)
        self._count(f"drag {a} -> {b} {'+'.join(modifiers)}")

    def lasso_pixels(self, points: list[tuple[float, float]]) -> None:
        """Ctrl-drag along a closed outline through image pixels: one action."""
        to_client = "([u, v]) => window.pickgridTest.imageToClient(u, v)"
        outline = [self.page.evaluate(to_client, list(p)) for p in points]
        self.page.keyboard.down("Control")
        self.page.mouse.move(outline[0]["x"], outline[0]["y"])
        self.page.mouse.down()
        for p in outline[1:] + outline[:1]:
            self.page.mouse.move(p["x"], p["y"], steps=5)
        self.page.mouse.up()
        self.page.keyboard.up("Control")
        self._count(f"lasso through {len(points)} points")

    def click(self, selector: str) -> None:
        self.page.click(selector)
        self._count(f"click {selector}")

    def press(self, key: str) -> None:
        self.page.keyboard.press(key)
        self._count(f"key {key}")

    def settle(self, timeout: float = 20_000) -> None:
        """Wait until every change the page sent has been answered (not an action)."""
        self.page.wait_for_function(SETTLED, timeout=timeout)

    def _count(self, what: str) -> None:
        self.actions += 1
        self.log.append(what)


def open_annotator(
    browser, server, token: str, scan_id: int | None = None, scale: float = 1, clock=False
):
    """A new page signed in with token, showing scan_id (or the queue's next scan); with `clock`,
    the page's timers run on Playwright's clock (`page.clock.fast_forward`)."""
    context = browser.new_context(
        viewport={"width": 1400, "height": 860}, device_scale_factor=scale
    )
    page = context.new_page()
    if clock:
        page.clock.install()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
    hash_part = f"#scan={scan_id}" if scan_id is not None else ""
    page.goto(f"{server.url}/?token={token}{hash_part}")
    page.wait_for_function(SHOWN_AND_SETTLED, timeout=20_000)
    page.js_errors = errors
    return page


def server_labels(server, scan_id: int) -> list[dict]:
    r = server.admin.get(f"/api/scans/{scan_id}/labels")
    assert r.status_code == 200, r.text
    return r.json()


def lift_to_top(tray: TrayScan, u: float, v: float) -> np.ndarray:
    """World point (3,) metres where the ray through pixel (u, v) meets the products' top plane."""
    origin, dirs = tray.camera.rays_world(np.array([[u, v]], dtype=float))
    top_z = tray.products[0].centre_world[2]
    t = (top_z - origin[2]) / dirs[0, 2]
    return origin + t * dirs[0]


def image_angle(tray: TrayScan, u: float, v: float, yaw: float) -> float:
    """Image angle atan2(dv, du) of the arrow of a label with world yaw `yaw` at pixel (u, v)."""
    p = lift_to_top(tray, u, v)
    q = p + 1e-3 * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    a, b = tray.camera.project_world(np.array([p, q]))
    return float(np.arctan2(b[1] - a[1], b[0] - a[0]))


def world_yaw_of_drag(tray: TrayScan, a: tuple[float, float], b: tuple[float, float]) -> float:
    """World yaw (about z) of the direction from pixel a to pixel b on the products' top plane."""
    p, q = lift_to_top(tray, *a), lift_to_top(tray, *b)
    return float(np.arctan2(q[1] - p[1], q[0] - p[0]))


def match_to_truth(tray: TrayScan, labels: list[dict]) -> dict[tuple[int, int], float]:
    """For each label, the nearest product (by top-face distance): {product index: error metres}.
    A product matched twice keeps its worst error, so duplicates cannot hide a missed product."""
    matched: dict[tuple[int, int], float] = {}
    for label in labels:
        p = lift_to_top(tray, label["u"], label["v"])
        errors = [
            (float(np.linalg.norm(p[:2] - t.centre_world[:2])), tuple(t.index))
            for t in tray.products
        ]
        err, index = min(errors)
        matched[index] = max(err, matched.get(index, 0.0))
    return matched


def print_actions(labeller: Labeller, title: str) -> None:
    print(
        f"\n{title}: {labeller.actions} labeller actions: {'; '.join(labeller.log)}",
        file=sys.stdout,
    )


SEED_CELLS = [(0, 0), (0, 1), (1, 0)]  # first two in one row, as the grid tool asks


def pixel_of(tray, cell):
    (product,) = [p for p in tray.truth.products if tuple(p.index) == cell]
    return float(product.pixel[0]), float(product.pixel[1])


def seed_and_wait(lab: Labeller, tray) -> None:
    for cell in SEED_CELLS:
        lab.click_pixel(*pixel_of(tray, cell))
    lab.page.wait_for_function("Number(document.body.dataset.suggested) > 0", timeout=30_000)
    lab.settle()


def bottom_row_v(labels: dict) -> float:
    """v of the bottom row (largest v) of the labelled tray."""
    return max(label["v"] for label in labels.values())
