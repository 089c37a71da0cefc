"""Point clouds with holes: does `cfd.resample.hole_simplices` drop the Delaunay simplices that
bridge a pier (or a concave bank) and keep those of the flow's own mesh?

For each real mesh (the builtin solver's single / tandem / four-pier meshes in 2D, the tandem
in 3D, and the wall-layer meshes of the URANS references in data/references/, the builtin
flow solved on them), two clouds as a user's export gives them: the mesh points with the cell
values averaged to them ("points", ParaView's point export) and the cell centres with the cell
values ("centres", a cell export). Measured:

- the ratio each Delaunay simplex (of the points in the window plus the resampling margin,
  those overlapping the window) is tested by: its longest edge over the largest spacing of
  its points (``rule``: `cfd.resample.local_spacing`, the medians without the edges long for
  their other end), and, for comparison, over the plain medians (``plain_median``); for the
  simplices inside the mesh (centroid and edge midpoints in the mesh) and for those across a
  hole;
- the grid maps of the mesh and of the cloud, without piers (the obstacles are the cells
  without data): obstacle counts, cells that differ, the largest speed difference on the
  cells free in both, at 1 m cells and (2D) 0.25 m and 0.05 m cells.

Writes benchmarks/out/cloud_holes.json and benchmarks/figures/cloud_holes.png.
Usage: python benchmarks/cloud_holes.py [--quick] (2D builtin meshes and one reference only).
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyvista as pv
from scipy.spatial import Delaunay

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cfd.builtin import solve_builtin  # noqa: E402
from cfd.geometry import four_piers, single_pier, tandem_piers  # noqa: E402
from cfd.references import LAYOUTS  # noqa: E402
from cfd.resample import (  # noqa: E402
    CLOUD_MARGIN_CELLS,
    CLOUD_MARGIN_FRACTION,
    HOLE_EDGE_FACTOR,
    _median_by_point,
    flow_to_gridmap,
    local_spacing,
)
from tests.clouds import mesh_clouds  # noqa: E402

WINDOW_2D = (18.0, 15.0, 48.0, 45.0)


def builtin_flow(layout: str, height: float | None = None):
    """The builtin flow of one of the CLI's layouts (2D, or 3D with `height`)."""
    make = {"single": single_pier, "tandem": tandem_piers, "four": four_piers}[layout]
    return solve_builtin(make(height=height), mesh_size=1.0, near_size=0.1)   # the CLI default


def reference_flow(name: str, work: Path):
    """The builtin flow on a URANS reference's stored wall-layer mesh (a one-cell slab)."""
    lay = LAYOUTS[name]
    msh = work / f"{name}.msh"
    msh.write_bytes(gzip.decompress((ROOT / "data" / "references" / f"{name}.msh.gz")
                                    .read_bytes()))
    flow = solve_builtin(lay.domain(), msh_path=msh)
    return flow, lay.window()


def clouds(flow):
    """The two clouds of a mesh flow (`tests.clouds.mesh_clouds`), its metadata without the
    piers, as an export's would be."""
    return mesh_clouds(flow, {k: v for k, v in flow.metadata.items() if k != "piers"})


def in_mesh(mesh, pts, simp, nd):
    """A simplex lies in the mesh when its centroid and its edges' midpoints all do."""
    k = simp.shape[1]
    probes = [pts[simp].mean(axis=1)] + [0.5 * (pts[simp[:, i]] + pts[simp[:, j]])
                                         for i in range(k) for j in range(i + 1, k)]
    c = np.concatenate(probes)
    q = np.zeros((len(c), 3))
    q[:, :nd] = c
    if nd == 2:
        q[:, 2] = 0.5 * (mesh.bounds[4] + mesh.bounds[5])
    ok = np.asarray(pv.PolyData(q).sample(mesh)["vtkValidPointMask"]).astype(bool)
    return ok.reshape(len(probes), -1).all(axis=0)


def ratios(cloud, mesh, window, n):
    """Both ratios of the simplices overlapping the window, split by in-mesh / across a hole."""
    nd = len(window) // 2
    lo, hi = np.array(window[:nd]), np.array(window[nd:])
    margin = max(CLOUD_MARGIN_CELLS * (hi[0] - lo[0]) / n, CLOUD_MARGIN_FRACTION * (hi[0] - lo[0]))
    pts = cloud.points[:, :nd]
    pts = pts[np.all((pts >= lo - margin) & (pts <= hi + margin), axis=1)]
    simp = Delaunay(pts).simplices.astype(np.int64)
    ea, eb, length, inverse, spacing = local_spacing(pts[:, :2], simp)   # as the rule
    raw = _median_by_point(np.concatenate([ea, eb]), np.concatenate([length, length]), len(pts))
    rule = length[inverse].max(axis=1) / spacing[simp].max(axis=1)
    plain = length[inverse].max(axis=1) / raw[simp].max(axis=1)
    corners = pts[simp]
    overlap = np.all(corners.max(axis=1) >= lo, axis=1) & np.all(corners.min(axis=1) <= hi, axis=1)
    inside = in_mesh(mesh, pts, simp, nd)
    out = {"points": len(pts), "simplices": len(simp), "in_window": int(overlap.sum())}
    for name, r in (("rule", rule), ("plain_median", plain)):
        a, b = r[overlap & inside], r[overlap & ~inside]
        out[name] = {"mesh_q50_q99_max": [round(float(x), 3) for x in np.quantile(a, [.5, .99, 1])],
                     "hole_n": len(b),
                     "hole_min": round(float(b.min()), 3) if len(b) else None,
                     "hole_below_factor": int((b <= HOLE_EDGE_FACTOR).sum()),
                     "mesh_above_factor": int((a > HOLE_EDGE_FACTOR).sum())}
    out["_hist"] = (rule[overlap & inside], rule[overlap & ~inside])
    return out


def compare(mesh_flow, cloud, window, n):
    """Grid maps without piers from the mesh and from the cloud."""
    g0 = flow_to_gridmap(mesh_flow, window, n, piers=[], file="mesh")
    t = time.perf_counter()
    g1 = flow_to_gridmap(cloud, window, n, piers=[], file="cloud")
    secs = time.perf_counter() - t
    free = ~g0.obstacle & ~g1.obstacle
    dv = np.abs(g0.speed - g1.speed)[free]
    return {"n": n, "cells": int(g0.obstacle.size), "mesh_obstacles": int(g0.obstacle.sum()),
            "cloud_obstacles": int(g1.obstacle.sum()),
            "only_mesh": int((g0.obstacle & ~g1.obstacle).sum()),
            "only_cloud": int((g1.obstacle & ~g0.obstacle).sum()),
            "max_dspeed": round(float(dv.max()), 4) if dv.size else None,
            "p99_dspeed": round(float(np.quantile(dv, 0.99)), 4) if dv.size else None,
            "cloud_seconds": round(secs, 2)}, (g0, g1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", help="run only the cases whose label contains this")
    args = ap.parse_args()
    import logging
    logging.disable(logging.WARNING)
    cases = [("single", None), ("tandem", None), ("four", None)]
    if not args.quick:
        cases.append(("tandem", 10.0))
    refs = ["single_u1.2"] if args.quick else [
        n for n in LAYOUTS if (ROOT / "data" / "references" / f"{n}.msh.gz").is_file()]
    results, hists, maps = {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        runs = [(f"builtin {name}{' 3D' if h else ''}", lambda name=name, h=h: (
            builtin_flow(name, h), WINDOW_2D if h is None else
            (WINDOW_2D[0], WINDOW_2D[1], 0.0, WINDOW_2D[2], WINDOW_2D[3], h)))
            for name, h in cases]
        runs += [(f"reference {name}", lambda name=name: reference_flow(name, Path(tmp)))
                 for name in refs]
        for label, make in runs:
            if args.only and args.only not in label:
                continue
            flow, window = make()
            nd = len(window) // 2
            for kind, cloud in clouds(flow).items():
                key = f"{label} / {kind}"
                rec = ratios(cloud, flow.mesh, window, 30)
                hists[key] = rec.pop("_hist")
                rec["grids"] = []
                for n in ([30, 120, 600] if nd == 2 else [30]):
                    r, g = compare(flow, cloud, window, n)
                    rec["grids"].append(r)
                    if n == 120 and label == "builtin single":
                        maps[kind] = g
                results[key] = rec
                print(key, json.dumps(rec), flush=True)
    out = ROOT / "benchmarks" / "out"
    out.mkdir(parents=True, exist_ok=True)
    if args.only:
        return 0
    (out / "cloud_holes.json").write_text(json.dumps(results, indent=1) + "\n")
    plot(hists, maps, ROOT / "benchmarks" / "figures" / "cloud_holes.png")
    return 0


def plot(hists, maps, png: Path):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    bins = np.logspace(-0.3, 2.2, 80)
    ax = axes[0]
    for kind, colour in (("points", "C0"), ("centres", "C1")):
        inside = np.concatenate([h[0] for k, h in hists.items() if k.endswith(kind)])
        hole = np.concatenate([h[1] for k, h in hists.items() if k.endswith(kind)])
        ax.hist(inside, bins, histtype="step", color=colour, label=f"{kind}: in the mesh")
        ax.hist(hole, bins, histtype="stepfilled", alpha=0.35, color=colour,
                label=f"{kind}: across a hole")
    ax.axvline(HOLE_EDGE_FACTOR, color="k", ls="--", label=f"HOLE_EDGE_FACTOR {HOLE_EDGE_FACTOR:g}")
    ax.set(xscale="log", yscale="log", xlabel="longest edge / largest spacing of its points",
           ylabel="simplices", title="all meshes, simplices overlapping the window")
    ax.legend(fontsize=7)
    for ax, kind in zip(axes[1:], ("points", "centres"), strict=True):
        if kind not in maps:
            continue
        g0, g1 = maps[kind]
        img = g0.obstacle.astype(int) + 2 * g1.obstacle.astype(int)
        ax.imshow(img.T, origin="lower", cmap="viridis", vmin=0, vmax=3)
        ax.set(xlim=(38, 70), ylim=(44, 76), title=f"single pier, 0.25 m cells, {kind}: "
               f"no data in mesh only {(img == 1).sum()}, cloud only {(img == 2).sum()}, "
               f"both {(img == 3).sum()}")
        ax.title.set_fontsize(8)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(png, dpi=90)


if __name__ == "__main__":
    raise SystemExit(main())
