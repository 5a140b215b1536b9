"""Products: their size, their object-scan model (a blob) and the face a labeller asked for."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from pickgrid.store.errors import Conflict, NotFound
from pickgrid.store.models import ModelStatus, Product


def get_product(session: Session, product_id: int) -> Product:
    product = session.get(Product, product_id)
    if product is None:
        raise NotFound(f"product {product_id} does not exist")
    return product


def list_products(session: Session) -> list[Product]:
    return list(session.scalars(select(Product).order_by(Product.id)))


def create_product(
    session: Session, name: str, width: float, length: float, height: float
) -> Product:
    product = Product(name=name, width=width, length=length, height=height)
    session.add(product)
    session.flush()
    return product


def require_model(product: Product) -> str:
    """The model blob of `product`, or Conflict when it has none yet."""
    if product.model_blob is None or product.model_status != ModelStatus.ready.value:
        raise Conflict(
            f"product {product.id} has no object model yet (status {product.model_status})"
        )
    return product.model_blob
