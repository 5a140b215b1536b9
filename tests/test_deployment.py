"""The deployment files parse and wire the services together as documented."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_compose_file_defines_database_api_and_worker() -> None:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    services = compose["services"]
    assert set(services) == {"db", "api", "worker"}
    assert services["api"]["environment"]["PICKGRID_DATABASE_URL"].startswith(
        "postgresql+psycopg://"
    )
    assert services["api"]["depends_on"]["db"]["condition"] == "service_healthy"
    assert "pickgrid worker" in " ".join(services["worker"]["command"])


def test_compose_config_is_valid_where_docker_compose_exists() -> None:
    docker = shutil.which("docker")
    if (
        docker is None
        or subprocess.run([docker, "compose", "version"], capture_output=True).returncode != 0
    ):
        return  # no compose client on this machine; the structural test above still ran
    result = subprocess.run(
        [docker, "compose", "config", "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"PICKGRID_ADMIN_TOKEN": "x", "PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 0, result.stderr


def test_ci_runs_the_readme_test_command() -> None:
    assert "make test" in (ROOT / ".ci" / "run").read_text()
    readme = (ROOT / "README.md").read_text()
    assert "make run" in readme and "make test" in readme
