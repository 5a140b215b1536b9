"""The `pickgrid` command line: migrate, token create, the worker's calibration file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pickgrid.blas import limit_blas_threads
from pickgrid.cli import _calibration, build_parser


def _run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {"PICKGRID_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [sys.executable, "-m", "pickgrid.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


def test_migrate_then_token_create_prints_a_token_once(tmp_path: Path) -> None:
    assert _run(tmp_path, "migrate").returncode == 0
    assert (tmp_path / "pickgrid.db").is_file()
    created = _run(tmp_path, "token", "create", "--role", "labeller", "--name", "ana")
    assert created.returncode == 0 and created.stdout.strip().startswith("pg_")
    again = _run(tmp_path, "token", "create", "--role", "labeller", "--name", "ana")
    assert again.returncode == 2 and "already exists" in again.stderr


def test_worker_calibration_file_is_read_and_checked(tmp_path: Path) -> None:
    good = tmp_path / "cell.json"
    good.write_text(
        json.dumps(
            {
                "camera_pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                "place_position": [0.4, 0.0, 0.1],
                "place_yaw": 0.0,
            }
        )
    )
    assert _calibration(str(good))["place_position"] == [0.4, 0.0, 0.1]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"camera_pos": []}))
    with pytest.raises(SystemExit, match="unknown keys"):
        _calibration(str(bad))


def test_worker_command_takes_the_contract_flags() -> None:
    args = build_parser().parse_args(
        [
            "worker",
            "--server",
            "http://x",
            "--token",
            "t",
            "--robot",
            "xarm",
            "--camera",
            "realsense",
        ]
    )
    assert (args.server, args.token, args.robot, args.camera) == (
        "http://x",
        "t",
        "xarm",
        "realsense",
    )


def test_the_demo_command_and_the_sim_cell_feeding_flags() -> None:
    demo = build_parser().parse_args(["demo", "--port", "8100"])
    assert (demo.host, demo.port, demo.feed_interval, demo.queue_low) == (
        "127.0.0.1",
        8100,
        20.0,
        3,
    )
    worker = build_parser().parse_args(
        ["worker", "--server", "http://x", "--token", "t", "--feed-interval", "5"]
        + ["--queue-low", "2", "--operator-token", "op"]
    )
    assert (worker.feed_interval, worker.queue_low, worker.operator_token) == (5.0, 2, "op")


def test_a_robot_token_can_belong_to_a_worker_name(tmp_path: Path) -> None:
    backend = str(Path(__file__).resolve().parents[1] / "backend")
    env = {"PICKGRID_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin", "PYTHONPATH": backend}

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        command = [sys.executable, "-m", "pickgrid.cli", "token", "create", *args]
        return subprocess.run(command, capture_output=True, text=True, env=env, timeout=120)

    created = run("--role", "robot", "--name", "cell-a-token", "--worker", "cell-A")
    assert created.returncode == 0 and created.stdout.strip().startswith("pg_")
    taken = run("--role", "robot", "--name", "other", "--worker", "cell-A")
    assert taken.returncode == 2 and "already has a token" in taken.stderr
    labeller = run("--role", "labeller", "--name", "ana", "--worker", "cell-B")
    assert labeller.returncode == 2 and "only robot tokens" in labeller.stderr


def test_secrets_are_masked_in_log_lines() -> None:
    from pickgrid.cli import mask_secrets

    line = '127.0.0.1:5 - "GET /api/ws?token=pg_abc&x=1 HTTP/1.1" 101; Authorization: Bearer pg_def'
    assert mask_secrets(line) == (
        '127.0.0.1:5 - "GET /api/ws?token=***&x=1 HTTP/1.1" 101; Authorization: Bearer ***'
    )


def test_blas_runs_one_thread_unless_the_operator_says_otherwise() -> None:
    environ: dict[str, str] = {}
    limit_blas_threads(environ)
    assert environ == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    mine = {"OPENBLAS_NUM_THREADS": "4"}
    limit_blas_threads(mine)
    assert mine["OPENBLAS_NUM_THREADS"] == "4" and mine["OMP_NUM_THREADS"] == "1"
    # the setting is read when numpy loads: the command line must not load it before main runs
    loaded = subprocess.run(
        [sys.executable, "-c", "import sys, pickgrid.cli; print('numpy' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert loaded.stdout.strip() == "False", loaded.stderr
