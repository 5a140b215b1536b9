"""`pickgrid` command line: serve, migrate, worker, demo, token, export. Logging is configured here only."""

from __future__ import annotations

import argparse
import logging
import os
import re
import secrets
import sys
from collections.abc import Sequence
from typing import Any

from pickgrid.blas import limit_blas_threads
from pickgrid.config import Settings, get_settings

logger = logging.getLogger("pickgrid")

# `token=...` in a query string (uvicorn's access log, WebSocket connects) and bearer credentials
SECRET_PATTERNS = (
    re.compile(r"(?i)([?&]token=)[^&\s\"']+"),
    re.compile(r"(?i)(\bbearer\s+)[^\s\"',]+"),
)
MASK = "***"


def mask_secrets(text: str) -> str:
    """`text` with query tokens and bearer tokens replaced by ***."""
    for pattern in SECRET_PATTERNS:
        text = pattern.sub(rf"\g<1>{MASK}", text)
    return text


class SecretMaskFilter(logging.Filter):
    """Masks tokens in every record that reaches the handler (ours, uvicorn's, httpx's)."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        masked = mask_secrets(message)
        if masked != message:
            record.msg, record.args = masked, None
        return True


def _configure_logging(level: str) -> None:
    from pickgrid.logs import RequestIdFilter

    handler = logging.StreamHandler()
    handler.addFilter(SecretMaskFilter())
    handler.addFilter(RequestIdFilter())
    handler.setFormatter(
        logging.Formatter("%(asctime)s %(levelname)-7s %(name)s [%(request_id)s] %(message)s")
    )
    logging.basicConfig(level=level.upper(), handlers=[handler], force=True)
    if level.upper() != "DEBUG":  # one line per HTTP call, the worker's polls included, is noise
        for chatty in ("httpx", "uvicorn.access"):
            logging.getLogger(chatty).setLevel(logging.WARNING)


def _serve(args: argparse.Namespace, settings: Settings) -> int:
    import uvicorn

    from pickgrid.api.app import create_app

    workers = args.workers or settings.workers
    if workers > 1 and not settings.resolved_database_url.startswith("postgresql"):
        print(
            "error: --workers above 1 needs PostgreSQL (set PICKGRID_DATABASE_URL); with SQLite "
            "one process serves",
            file=sys.stderr,
        )
        return 2
    url = f"http://{args.host}:{args.port}"
    if settings.admin_token:  # the operator's own secret: never printed
        print(f"pickgrid serving {url}/  (admin token: from PICKGRID_ADMIN_TOKEN)", flush=True)
    else:  # generated for this run: shown once, or nobody could sign in
        settings = settings.model_copy(
            update={"admin_token": "pg_admin_" + secrets.token_urlsafe(16)}
        )
        logger.warning("no PICKGRID_ADMIN_TOKEN set; generated one for this run")
        print(f"pickgrid serving {url}/  (admin token: {settings.admin_token})", flush=True)
        print(f"  sign in: {url}/?token={settings.admin_token}", flush=True)
    options: dict[str, Any] = {
        "host": args.host,
        "port": args.port,
        "log_config": None,
        "log_level": settings.log_level.lower(),
        "access_log": settings.log_level.upper() == "DEBUG",  # else errors and slow requests only
        "ws": "websockets-sansio",
        # events are ~100-byte JSON sent to every browser: compressing each (permessage-deflate,
        # which browsers offer) cost the server ~5 us per frame and client, the client ~2 us, for
        # a few dozen bytes saved
        "ws_per_message_deflate": False,
    }
    if workers == 1:
        uvicorn.run(create_app(settings), **options)
        return 0
    _prepare_database(settings)  # once, before the workers start
    os.environ["PICKGRID_ADMIN_TOKEN"] = str(settings.admin_token)  # the workers read settings
    uvicorn.run("pickgrid.cli:worker_app", factory=True, workers=workers, **options)
    return 0


def worker_app() -> Any:
    """The app of one `serve --workers N` process, from the environment's settings."""
    from pickgrid.api.app import create_app

    settings = get_settings()
    _configure_logging(settings.log_level)
    return create_app(settings)


def _prepare_database(settings: Settings) -> None:
    from pickgrid.store.db import make_engine, make_session_factory
    from pickgrid.store.migrate import upgrade
    from pickgrid.store.users import ensure_admin

    engine = make_engine(settings.resolved_database_url)
    upgrade(engine)
    if settings.admin_token:
        with make_session_factory(engine)() as session:
            ensure_admin(session, settings.admin_token)
            session.commit()
    engine.dispose()


def _migrate(_args: argparse.Namespace, settings: Settings) -> int:
    from pickgrid.store.db import make_engine
    from pickgrid.store.migrate import upgrade

    engine = make_engine(settings.resolved_database_url)
    upgrade(engine)
    engine.dispose()
    return 0


def _token_create(args: argparse.Namespace, settings: Settings) -> int:
    from pickgrid.store.db import make_engine, make_session_factory
    from pickgrid.store.errors import StoreError
    from pickgrid.store.migrate import upgrade
    from pickgrid.store.users import create_user

    engine = make_engine(settings.resolved_database_url)
    upgrade(engine)
    with make_session_factory(engine)() as session:
        try:
            user, token = create_user(session, args.name, args.role, worker=args.worker)
        except StoreError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        session.commit()
    print(token)
    return 0


WORKER_OPTIONS = (
    "worker_name",
    "poll_interval",
    "lease_seconds",
    "heartbeat_interval",
    "cell",
    "arm_ip",
    "once",
    "demo_scans",
    "cell_report",
    "sim_seconds_per_metre",
    "camera_serial",
    "camera_recording",
    "product_id",
    "feed_interval",
    "queue_low",
    "operator_token",
)
CALIBRATION_KEYS = ("camera_pose", "scan_pose", "place_position", "place_yaw")


def _calibration(path: str | None) -> dict[str, object]:
    """The cell's calibration JSON: camera_pose and scan_pose (4x4, robot base frame), place_position
    ([x, y, z] metres) and place_yaw (radians)."""
    if not path:
        return {}
    import json
    from pathlib import Path

    data = json.loads(Path(path).read_text())
    unknown = sorted(set(data) - set(CALIBRATION_KEYS))
    if unknown:
        raise SystemExit(
            f"calibration {path}: unknown keys {unknown}; expected {list(CALIBRATION_KEYS)}"
        )
    return data


def _worker(args: argparse.Namespace, _settings: Settings) -> int:
    from pickgrid.worker.main import run_worker

    options = {k: v for k, v in vars(args).items() if k in WORKER_OPTIONS and v is not None}
    options.update(_calibration(args.calibration))
    jobs = run_worker(args.server, args.token, args.robot, args.camera, **options)
    logger.info("worker stopped after %s jobs", jobs)
    return 0


def _demo(args: argparse.Namespace, settings: Settings) -> int:
    from pickgrid.worker.demo_run import DemoOptions, run_demo

    options = DemoOptions(
        host=args.host,
        port=args.port,
        data_dir=settings.data_dir,
        admin_token=settings.admin_token,
        feed_interval=args.feed_interval,
        queue_low=args.queue_low,
    )
    jobs = run_demo(options)
    logger.info("demo stopped after %s jobs", jobs)
    return 0


def _export(args: argparse.Namespace, settings: Settings) -> int:
    from pickgrid.store.export import export_dataset

    summary = export_dataset(
        settings,
        args.out,
        fmt=args.format,
        cell=args.cell,
        product_id=args.product,
        since=args.since,
        until=args.until,
        progress=not args.quiet,
    )
    print(f"exported {summary['images']} scans, {summary['annotations']} labels to {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pickgrid", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="run the API and the browser UI")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument(
        "--workers",
        type=int,
        default=None,
        help="API processes on this host (PostgreSQL only; default PICKGRID_WORKERS or 1)",
    )
    serve.set_defaults(run=_serve)

    sub.add_parser("migrate", help="create or migrate the database schema").set_defaults(
        run=_migrate
    )

    token = sub.add_parser("token", help="manage tokens")
    token_sub = token.add_subparsers(dest="token_command", required=True)
    create = token_sub.add_parser("create", help="create a user and print its token")
    create.add_argument("--role", required=True, choices=["admin", "labeller", "robot", "model"])
    create.add_argument("--name", required=True)
    create.add_argument(
        "--worker", help="robot tokens: the cell/worker name the token acts as, and only that"
    )
    create.set_defaults(run=_token_create)

    worker = sub.add_parser("worker", help="run a robot worker against a pickgrid server")
    worker.add_argument("--server", required=True)
    worker.add_argument("--token", required=True)
    worker.add_argument("--robot", choices=["sim", "xarm"], default="sim")
    worker.add_argument("--camera", choices=["sim", "realsense", "oak"], default="sim")
    worker.add_argument("--name", dest="worker_name")
    worker.add_argument("--cell")
    worker.add_argument("--arm-ip", dest="arm_ip")
    worker.add_argument("--poll-interval", dest="poll_interval", type=float)
    worker.add_argument("--lease-seconds", dest="lease_seconds", type=float)
    worker.add_argument("--demo-scans", dest="demo_scans", type=int)
    worker.add_argument(
        "--once", action="store_true", default=None, help="handle one job, then exit"
    )
    worker.add_argument(
        "--calibration", help="JSON with camera_pose, scan_pose, place_position, place_yaw"
    )
    worker.add_argument("--camera-serial", dest="camera_serial")
    worker.add_argument(
        "--camera-recording", dest="camera_recording", help="replay a RealSense recording"
    )
    worker.add_argument(
        "--product-id", dest="product_id", type=int, help="product of the scans it uploads"
    )
    worker.add_argument("--heartbeat-interval", dest="heartbeat_interval", type=float)
    worker.add_argument(
        "--cell-report", dest="cell_report", help="write the simulated cell's truth (JSON)"
    )
    worker.add_argument("--sim-seconds-per-metre", dest="sim_seconds_per_metre", type=float)
    worker.add_argument(
        "--feed-interval",
        dest="feed_interval",
        type=float,
        help="sim cell: seconds between looks at the queue; a new tray while it is short",
    )
    worker.add_argument(
        "--queue-low", dest="queue_low", type=int, help="sim cell: feed below this many scans"
    )
    worker.add_argument(
        "--operator-token",
        dest="operator_token",
        help="sim cell: a labeller/admin token that sets the product's requested rotation",
    )
    worker.set_defaults(run=_worker)

    demo = sub.add_parser(
        "demo", help="the server, the UI and a simulated robot cell that keeps the queue fed"
    )
    demo.add_argument("--host", default="127.0.0.1")
    demo.add_argument("--port", type=int, default=8000)
    demo.add_argument(
        "--feed-interval", type=float, default=20.0, help="seconds between new trays (default 20)"
    )
    demo.add_argument(
        "--queue-low", type=int, default=3, help="new trays while fewer scans wait (default 3)"
    )
    demo.set_defaults(run=_demo)

    export = sub.add_parser("export", help="export labelled data for training")
    export.add_argument("--out", required=True, help="output directory")
    export.add_argument("--format", choices=["coco", "jsonl"], default="coco")
    export.add_argument("--cell")
    export.add_argument("--product", type=int)
    export.add_argument("--since", help="ISO time")
    export.add_argument("--until", help="ISO time")
    export.add_argument("--quiet", action="store_true")
    export.set_defaults(run=_export)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    limit_blas_threads(os.environ)
    args = build_parser().parse_args(argv)
    settings = get_settings()
    _configure_logging(settings.log_level)
    return int(args.run(args, settings) or 0)


if __name__ == "__main__":
    sys.exit(main())
