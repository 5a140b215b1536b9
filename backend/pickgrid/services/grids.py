"""The grid seam: the contract's GridSpec <-> the numeric core's Grid, results to response models,
and which saved template a scan loads. The core (`pickgrid.grid`) knows nothing of pydantic."""

from __future__ import annotations

from sqlalchemy.orm import Session

from pickgrid import contract
from pickgrid.api.errors import InvalidRequest
from pickgrid.grid import Grid, GridResult
from pickgrid.store import grids, scans
from pickgrid.store.errors import Conflict
from pickgrid.store.models import GridTemplate, Scan, User

MAX_GRID_CELLS = 10000  # cells in a grid the UI sends (a 100 x 100 pallet)


def to_core(spec: contract.GridSpec) -> Grid:
    """The core's grid (axes normalised, checked) from a validated GridSpec of at most MAX_GRID_CELLS."""
    if spec.counts[0] * spec.counts[1] > MAX_GRID_CELLS:
        raise InvalidRequest(f"grid: at most {MAX_GRID_CELLS} cells, got counts {spec.counts}")
    return Grid.from_arrays(
        spec.origin,
        spec.axes,
        spec.steps,
        spec.counts,
        spec.plane.point,
        spec.plane.normal,
        stagger=spec.stagger,
        yaw=spec.yaw,
        object_size=spec.object_size,
        method=spec.method,
    )


def spec_of(grid: Grid) -> contract.GridSpec:
    return contract.GridSpec(
        origin=[float(x) for x in grid.origin],
        axes=[[float(x) for x in axis] for axis in grid.axes],
        steps=[float(s) for s in grid.steps],
        counts=[int(c) for c in grid.counts],
        plane=contract.PlaneSpec(
            point=[float(x) for x in grid.plane.point],
            normal=[float(x) for x in grid.plane.normal],
        ),
        stagger=float(grid.stagger),
        yaw=float(grid.yaw),
        object_size=None if grid.object_size is None else [float(x) for x in grid.object_size],
        method=grid.method,
    )


def suggestions(items: list[dict[str, object]]) -> list[contract.GridSuggestion]:
    return [contract.GridSuggestion.model_validate(item) for item in items]


def suggest_out(result: GridResult) -> contract.GridSuggestOut:
    return contract.GridSuggestOut(
        grid=spec_of(result.grid),
        suggestions=suggestions(result.suggestions),
        axis_support=result.axis_support,
        warnings=list(result.warnings),
        method=result.method,
        notice=result.notice,
        evidence=dict(result.evidence),
    )


def stored(template: GridTemplate) -> Grid:
    """A saved template's grid (stored as the JSON of a GridSpec)."""
    return to_core(contract.GridSpec.model_validate(template.grid))


def template_for(session: Session, scan: Scan, template_id: int | None) -> GridTemplate:
    """`template_id`, or the newest template of the scan's product, else the newest of all."""
    if template_id is not None:
        return grids.get_template(session, template_id)
    candidates = grids.list_templates(
        session, product_id=scan.product_id, limit=1
    ) or grids.list_templates(session, limit=1)
    if not candidates:
        raise Conflict("no grid template has been saved yet")
    return candidates[0]


def save_state(
    session: Session,
    user: User,
    scan_id: int,
    grid: dict[str, object] | None,
    yaw_offset: float,
    version: int | None,
) -> Scan:
    """Keep the grid being edited on the scan (None clears it). With `version` the write lands only
    on that grid_version, else StaleVersion (409 with the current grid); commits."""
    scan = scans.scan_for_editing(session, scan_id, user)
    state = None
    if grid is not None:
        checked = Grid.from_dict(grid).to_dict()
        cells = int(checked["counts"][0]) * int(checked["counts"][1])
        if cells > MAX_GRID_CELLS:
            raise InvalidRequest(
                f"grid: at most {MAX_GRID_CELLS} cells, got counts {checked['counts']}"
            )
        state = {"grid": checked, "yaw_offset": yaw_offset}
    scans.save_grid_state(session, scan, state, version)
    session.commit()
    return scan
