"""A mesh flow as the two point clouds a user's export of it would be: its mesh points (cell
values averaged to them) and its cell centres, no cells. Used by tests/test_resample.py and
benchmarks/cloud_holes.py."""

import numpy as np

from cfd.artifact import FlowField


def mesh_clouds(flow, metadata: dict) -> dict[str, FlowField]:
    """{'points': the mesh points a cell uses, 'centres': the cell centres}, each a
    FlowField of `flow`'s velocity with `metadata` (plus ``ndim``)."""
    grid = flow.mesh.copy()
    grid.clear_data()
    grid.cell_data["U"] = flow.velocity
    used = np.unique(grid.cell_connectivity)             # not the points no cell uses
    pts = grid.cell_data_to_point_data()
    meta = {**metadata, "ndim": flow.ndim}
    return {"points": FlowField(np.asarray(grid.points)[used],
                                np.asarray(pts.point_data["U"])[used], meta),
            "centres": FlowField(np.asarray(grid.cell_centers().points), flow.velocity, meta)}
