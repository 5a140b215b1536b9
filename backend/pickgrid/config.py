"""The one typed settings object, read from `PICKGRID_*` environment variables.

Nothing else in pickgrid reads `os.environ`.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Server settings; every field can be set as `PICKGRID_<NAME>`."""

    model_config = SettingsConfigDict(env_prefix="PICKGRID_", extra="ignore")

    data_dir: Path = Field(
        default=Path("data"), description="where blobs and the default SQLite database live"
    )
    database_url: str | None = Field(
        default=None, description="SQLAlchemy URL; default sqlite under data_dir"
    )
    admin_token: str | None = Field(default=None, description="a bearer token with every role")
    log_level: str = "INFO"
    frontend_dir: Path = Field(
        default=Path(__file__).resolve().parents[2] / "frontend",
        description="the browser UI's files (index.html, js/, css/), served at / and /static",
    )
    workers: int = Field(
        default=1, ge=1, le=64, description="API processes of `pickgrid serve` (PostgreSQL only)"
    )
    compute_workers: int | None = Field(
        default=None,
        ge=0,
        le=64,
        description="grid worker processes per API process (default: cores - 1, at most 2; "
        "0 = in the request's thread)",
    )

    max_upload_bytes: int = 32 * 1024 * 1024  # bytes per uploaded file
    max_json_bytes: int = 4 * 1024 * 1024  # bytes of a JSON (or any non-multipart) request body
    max_form_parts: int = 140  # parts of one multipart body (files and fields)
    max_image_pixels: int = 4096 * 4096  # pixels per image, read from the header before decoding
    max_views: int = 64  # object-scan views per model upload
    labeller_lease_seconds: float = 600.0  # seconds a labeller holds a scan from the queue
    max_labeller_lease_seconds: float = 3600.0  # seconds; longer scan leases asked for are refused
    max_job_lease_seconds: float = 600.0  # seconds; longer robot job leases asked for are refused
    job_max_attempts: int = 3  # claims of one job before it fails for good
    lease_sweep_seconds: float = 2.0  # seconds between sweeps for expired job leases

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'pickgrid.db').resolve()}"

    @property
    def blob_dir(self) -> Path:
        return self.data_dir / "blobs"


@lru_cache
def get_settings() -> Settings:
    """Settings from the environment, validated once per process."""
    return Settings()
