"""Saved grid templates, loaded onto the next scan of the same tray."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from pickgrid.store.errors import NotFound
from pickgrid.store.models import GridTemplate


def save_template(
    session: Session,
    name: str,
    grid: dict[str, Any],
    scan_id: int | None,
    product_id: int | None,
    user_id: int | None,
) -> GridTemplate:
    template = GridTemplate(
        name=name, grid=grid, scan_id=scan_id, product_id=product_id, created_by=user_id
    )
    session.add(template)
    session.flush()
    return template


def get_template(session: Session, template_id: int) -> GridTemplate:
    template = session.get(GridTemplate, template_id)
    if template is None:
        raise NotFound(f"grid template {template_id} does not exist")
    return template


def list_templates(
    session: Session, product_id: int | None = None, limit: int = 50
) -> list[GridTemplate]:
    query = select(GridTemplate).order_by(GridTemplate.created_at.desc(), GridTemplate.id.desc())
    if product_id is not None:
        query = query.where(GridTemplate.product_id == product_id)
    return list(session.scalars(query.limit(limit)))
