"""Canvas and region-list cost with many labels, in real Chromium against a real `pickgrid serve`.

    PYTHONPATH=backend:. .venv/bin/python benchmarks/canvas.py            # 12, 100 and 300 labels
    PYTHONPATH=backend:. .venv/bin/python benchmarks/canvas.py --labels 300 --frames 120

For each label count: a 1280x720 page shows a simulated tray scan with that many labels (a third
each suggested, accepted, rejected; one selected), then
- zoom: the labeller zooms (`+`/`-` alternately) `frames` times, one redraw each;
- select: Tab steps through the suggestions `frames` times (canvas + region list + side panel);
- live: the labels are reloaded from the server 20 times (a live update: every row compared, the
  canvas redrawn).
Chromium's own main-thread busy time (CDP `Performance.getMetrics` TaskDuration) is divided by the
number of updates: milliseconds of main-thread work per update, independent of the display's 60 Hz.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright
from tests.api.scanfactory import png
from tests.browser.browser_support import SETTLED, SHOWN_AND_SETTLED
from tests.browser.conftest import serve
from tests.served import CHROMIUM, CHROMIUM_ARGS

from pickgrid.sim.tray import TraySpec, render_tray_scan


def upload(server, n: int, seed: int) -> int:
    """A tray scan with n labels spread over it; returns the scan id."""
    tray = render_tray_scan(TraySpec(rows=3, cols=4, seed=seed))
    meta = {"camera": tray.camera.to_dict(), "kind": "pick", "cell": f"bench-{n}"}
    files = {
        "rgb": ("rgb.png", io.BytesIO(png(tray.rgb)), "image/png"),
        "depth": ("depth.png", io.BytesIO(png(tray.depth_raw.astype(np.uint16))), "image/png"),
    }
    r = server.admin.post("/api/scans", files=files, data={"meta": json.dumps(meta)})
    assert r.status_code == 201, r.text
    scan_id = r.json()["id"]
    rng = np.random.default_rng(seed)
    statuses = ["suggested", "accepted", "rejected"]
    labels = [
        {
            "kind": "pick",
            "u": float(rng.uniform(40, 1240)),
            "v": float(rng.uniform(40, 680)),
            "yaw": float(rng.uniform(-3, 3)),
            "status": statuses[i % 3],
            "source": "grid" if i % 3 == 0 else "manual",
        }
        for i in range(n)
    ]
    r = server.admin.post(f"/api/scans/{scan_id}/labels/bulk", json={"labels": labels})
    assert r.status_code in (200, 201), r.text
    return scan_id


def task_ms(cdp) -> float:
    metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
    return 1000.0 * metrics["TaskDuration"]


def measure(page, cdp, keys: list[str], frames: int) -> float:
    """Main-thread milliseconds per key press (each waits for the page to settle and paint)."""
    page.wait_for_function(SETTLED)
    before = task_ms(cdp)
    for i in range(frames):
        page.keyboard.press(keys[i % len(keys)])
        page.wait_for_function(SETTLED)
        page.evaluate("() => new Promise(r => requestAnimationFrame(() => r()))")
    return (task_ms(cdp) - before) / frames


def live_updates(page, cdp, server, scan_id: int, times: int) -> float:
    """Main-thread milliseconds per live label update (someone else moves one label)."""
    labels = server.admin.get(f"/api/scans/{scan_id}/labels").json()
    before = task_ms(cdp)
    for i in range(times):
        body = {"labels": [{"id": labels[0]["id"], "u": 100.0 + i}]}
        assert server.admin.patch("/api/labels", json=body).status_code == 200
        page.wait_for_function(
            f"window.pickgridTest.labels().some(l => l.id === {labels[0]['id']} && l.u === {100.0 + i})"
        )
        page.wait_for_function(SETTLED)
    return (task_ms(cdp) - before) / times


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--labels", type=int, nargs="*", default=[12, 100, 300])
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d, serve(Path(d)) as server, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for n in args.labels:
            scan_id = upload(server, n, seed=n)
            token = server.labeller()
            context = browser.new_context(viewport={"width": 1280, "height": 720})
            page = context.new_page()
            page.goto(f"{server.url}/?token={token}#scan={scan_id}")
            page.wait_for_function(SHOWN_AND_SETTLED, timeout=30_000)
            assert page.locator("#regions li[data-label-id]").count() == n
            cdp = context.new_cdp_session(page)
            cdp.send("Performance.enable")
            zoom = measure(page, cdp, ["+", "-"], args.frames)
            select = measure(page, cdp, ["Tab"], args.frames)
            live = live_updates(page, cdp, server, scan_id, 20)
            rows.append((n, zoom, select, live))
            context.close()
        browser.close()
    print("| labels | zoom: ms per redraw | Tab: ms per selection | live update: ms each |")
    print("| ---: | ---: | ---: | ---: |")
    for n, zoom, select, live in rows:
        print(f"| {n} | {zoom:.1f} | {select:.1f} | {live:.1f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
