"""OpenFOAM against the builtin solver: potentialFoam on the same mesh, and simpleFoam.

1. The potential solve on one mesh (default: the tandem domain at mesh size 0.25 m, about
   335k cells, the paper's mesh size): the builtin solver's potential (`wake=None`: read the
   .msh, FV operators, LU, GMRES) against `potentialFoam` on the same triangles extruded to a
   one-cell slab (prisms; gmshToFoam; GAMG to 1e-8, `--non-orth` non-orthogonal correctors),
   wall seconds of each, both read their mesh from disk. `--potential-size 0` skips it.
2. simpleFoam (k-ω SST, fixed iterations) on the paper's tandem domain (D = 2 m, Lu 15D, L 3D,
   Ld 46D, W 30D, 1.2 m/s) at three mesh resolutions: cells, seconds per stage, the
   OpenFOAM/builtin time ratio, the peak speed and the peak resident memory of the OpenFOAM
   child processes. `--sizes ""` skips it.

Ends with one line ``SUMMARY potential_cells=… builtin_potential_s=… potentialFoam_s=…
ratio=… builtin_potential_cpu_s=… potentialFoam_cpu_s=… cpu_ratio=…`` (ratio: builtin wall
seconds over potentialFoam's, measured in this run; the CPU pair: the builtin's process time
against potentialFoam's ExecutionTime, less sensitive to a busy machine).

    python benchmarks/bench_openfoam.py [--potential-size 0.25] [--non-orth 2] [--repeat 1]
                                        [--iterations 1000] [--threads 1] [--sizes 2,1,0.5]
                                        [--no-builtin]
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from cfd.boundaries import INLET, OUTLET, PIER, SIDE, classify_boxes
from cfd.builtin import BuiltinSolver, solve_builtin
from cfd.geometry import tandem_piers
from cfd.mesh import mesh_domain
from cfd.openfoam import openfoam_available, run_openfoam
from cfd.openfoam.case import _set_patch_types
from cfd.openfoam.environment import foam_env, run_utility

#: (mesh_size, near_size) in metres: about 5k, 20k and 90k cells on the paper's domain.
SIZES = {2.0: 0.2, 1.0: 0.1, 0.5: 0.05}


def bench_builtin(domain, mesh_size, near_size):
    """Seconds and peak speed of the builtin solver (calibrated wake) at this mesh size."""
    t0 = time.perf_counter()
    flow = solve_builtin(domain, mesh_size=mesh_size, near_size=near_size)
    return time.perf_counter() - t0, float(flow.speed.max())


PATCHES = {INLET: "inlet", OUTLET: "outlet", SIDE: "sides", PIER: "piers"}


def write_slab_msh(path: Path, mesh, domain, thickness: float) -> None:
    """The triangles of `mesh` (meshio) as one layer of prisms, gmsh 2.2 with patch groups."""
    pts = np.asarray(mesh.points)[:, :2]
    tri = np.concatenate([b.data for b in mesh.cells if b.type == "triangle"])
    n = len(pts)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    bnd = uniq[count == 1]
    a, b = pts[bnd[:, 0]], pts[bnd[:, 1]]
    kind = classify_boxes(np.minimum(a, b), np.maximum(a, b), domain)
    names = [(2, 1 + i, name) for i, name in enumerate(PATCHES.values())]
    names += [(2, 5, "frontAndBack"), (3, 6, "fluid")]
    rows = []
    for code, name in PATCHES.items():
        tag = next(t for _, t, nm in names if nm == name)
        e = bnd[kind == code]
        rows.append((3, tag, np.column_stack([e[:, 0], e[:, 1], e[:, 1] + n, e[:, 0] + n])))
    rows.append((2, 5, tri))
    rows.append((2, 5, tri[:, ::-1] + n))
    rows.append((6, 6, np.column_stack([tri, tri + n])))
    with open(path, "w") as fh:
        fh.write("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n")
        fh.write(f"{len(names)}\n" + "".join(f'{d} {t} "{nm}"\n' for d, t, nm in names))
        fh.write(f"$EndPhysicalNames\n$Nodes\n{2 * n}\n")
        xyz = np.column_stack([np.arange(1, 2 * n + 1), np.r_[pts[:, 0], pts[:, 0]],
                               np.r_[pts[:, 1], pts[:, 1]], np.r_[np.zeros(n),
                                                                  np.full(n, thickness)]])
        np.savetxt(fh, xyz, fmt=["%d", "%.17g", "%.17g", "%.17g"])
        total = sum(len(c) for _, _, c in rows)
        fh.write(f"$EndNodes\n$Elements\n{total}\n")
        first = 1
        for etype, tag, conn in rows:
            ids = np.arange(first, first + len(conn))
            first += len(conn)
            head = np.column_stack([ids, np.full(len(conn), etype), np.full(len(conn), 2),
                                    np.full(len(conn), tag), np.full(len(conn), tag)])
            np.savetxt(fh, np.column_stack([head, conn + 1]), fmt="%d")
        fh.write("$EndElements\n")


def write_potential_case(case: Path, domain, non_orth: int) -> None:
    """controlDict, fvSchemes, fvSolution, 0/U and 0/p of a potentialFoam case."""
    u = domain.inlet_speed
    head = 'FoamFile {{ version 2.0; format ascii; class {cls}; object {obj}; }}\n'
    files = {
        "system/controlDict": ("dictionary", "application potentialFoam; startFrom startTime; "
                               "startTime 0; stopAt endTime; endTime 1; deltaT 1; "
                               "writeControl timeStep; writeInterval 1; writeFormat binary;"),
        "system/fvSchemes": ("dictionary", "ddtSchemes { default steadyState; } gradSchemes "
                             "{ default Gauss linear; } divSchemes { default none; div(phi,U) "
                             "Gauss linear; } laplacianSchemes { default Gauss linear corrected; "
                             "} interpolationSchemes { default linear; } snGradSchemes "
                             "{ default corrected; }"),
        "system/fvSolution": ("dictionary", "solvers { Phi { solver GAMG; smoother DIC; "
                              "tolerance 1e-8; relTol 0; } } potentialFlow "
                              f"{{ nNonOrthogonalCorrectors {int(non_orth)}; }}"),
        "0/U": ("volVectorField", f"dimensions [0 1 -1 0 0 0 0]; internalField uniform "
                f"({u} 0 0); boundaryField {{ inlet {{ type fixedValue; value uniform "
                f"({u} 0 0); }} outlet {{ type zeroGradient; }} sides {{ type symmetry; }} "
                "piers { type slip; } frontAndBack { type empty; } }"),
        "0/p": ("volScalarField", "dimensions [0 2 -2 0 0 0 0]; internalField uniform 0; "
                "boundaryField { inlet { type zeroGradient; } outlet { type fixedValue; value "
                "uniform 0; } sides { type symmetry; } piers { type zeroGradient; } "
                "frontAndBack { type empty; } }"),
    }
    for rel, (cls, body) in files.items():
        path = case / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(head.format(cls=cls, obj=path.name) + body + "\n")


def bench_potential(domain, mesh_size: float, tmp: Path, non_orth: int, repeat: int) -> dict:
    """Wall seconds of the builtin potential solve and of potentialFoam on one mesh."""
    msh = tmp / "plane.msh"
    info = mesh_domain(domain, mesh_size, msh_path=msh)
    case = tmp / "potential"
    case.mkdir(exist_ok=True)
    write_slab_msh(case / "slab.msh", info.mesh, domain, 0.5 * max(p.d for p in domain.piers))
    write_potential_case(case, domain, non_orth)
    run_utility(["gmshToFoam", "slab.msh"], case, "gmshToFoam")
    _set_patch_types(case, three_d=False)
    tb, tf, tx, cb = [], [], [], []
    for k in range(repeat + 1):                 # run 0 warms up imports and file caches

        c0, t0 = time.process_time(), time.perf_counter()
        flow = BuiltinSolver(domain, msh_path=msh).solve(wake=None)
        c1, t1 = time.process_time(), time.perf_counter()
        with open(case / "log.potentialFoam", "w") as fh:
            subprocess.run(["potentialFoam"], cwd=case, env=foam_env(), stdout=fh,
                           stderr=subprocess.STDOUT, check=True)
        t2 = time.perf_counter()
        log = (case / "log.potentialFoam").read_text(errors="replace")
        if k:
            tb.append(t1 - t0)
            cb.append(c1 - c0)
            tf.append(t2 - t1)
            tx.append(float(re.findall(r"ExecutionTime = ([0-9.eE+-]+) s", log)[-1]))
    iters = [int(k) for k in re.findall(r"Solving for Phi.*No Iterations (\d+)", log)]
    from foamlib import FoamFieldFile

    u_foam = np.asarray(FoamFieldFile(case / "0" / "U").internal_field, dtype=float)
    return {"cells": info.n_cells, "builtin_s": statistics.median(tb),
            "foam_s": statistics.median(tf), "foam_exec_s": statistics.median(tx),
            "builtin_cpu_s": statistics.median(cb),
            "builtin_gmres": flow.metadata["gmres_iterations"],
            "builtin_peak": float(flow.speed.max()), "foam_gamg_iterations": iters,
            "foam_peak": float(np.linalg.norm(u_foam, axis=1).max()),
            "builtin_p99": float(np.percentile(flow.speed, 99)),
            "foam_p99": float(np.percentile(np.linalg.norm(u_foam, axis=1), 99)),
            "builtin_all": tb, "foam_all": tf}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--potential-size", type=float, default=0.25,
                    help="mesh size (m) of the potential comparison; 0 skips it")
    ap.add_argument("--non-orth", type=int, default=2,
                    help="potentialFoam's non-orthogonal correctors")
    ap.add_argument("--repeat", type=int, default=1, help="runs of the potential comparison")
    ap.add_argument("--keep", help="make the potential case in this folder and keep it")
    ap.add_argument("--iterations", type=int, default=1000)
    ap.add_argument("--average-last", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sizes", default=",".join(str(s) for s in SIZES))
    ap.add_argument("--no-builtin", action="store_true", help="skip the builtin solver")
    args = ap.parse_args()
    if not openfoam_available():
        raise SystemExit("OpenFOAM not installed (apt-get install -y openfoam)")
    domain = tandem_piers()
    summary = {}
    if args.potential_size > 0:
        with tempfile.TemporaryDirectory(prefix="bench_potential_") as tmp:
            work = Path(tmp) if args.keep is None else Path(args.keep)
            work.mkdir(parents=True, exist_ok=True)
            r = bench_potential(domain, args.potential_size, work, args.non_orth, args.repeat)
        print(f"potential flow, tandem domain, mesh size {args.potential_size:g} m, "
              f"{r['cells']} cells (same mesh; potentialFoam on its one-cell prism slab)")
        print(f"  builtin (read .msh, operators, LU, GMRES {r['builtin_gmres']} it): "
              f"{r['builtin_s']:.2f} s {[round(t, 2) for t in r['builtin_all']]} wall, "
              f"{r['builtin_cpu_s']:.2f} s CPU, peak "
              f"{r['builtin_peak']:.3f} m/s")
        print(f"  potentialFoam ({args.non_orth} non-orth. correctors, GAMG iterations "
              f"{r['foam_gamg_iterations']}): {r['foam_s']:.2f} s wall "
              f"{[round(t, 2) for t in r['foam_all']]}, ExecutionTime (CPU) "
              f"{r['foam_exec_s']:.2f} s, "
              f"peak {r['foam_peak']:.3f} m/s")
        print(f"  speed 99th percentile: builtin {r['builtin_p99']:.3f}, potentialFoam "
              f"{r['foam_p99']:.3f} m/s")
        print(f"  builtin / potentialFoam: {r['builtin_s'] / r['foam_s']:.2f} wall, "
              f"{r['builtin_cpu_s'] / r['foam_exec_s']:.2f} CPU", flush=True)
        summary = {"potential_cells": r["cells"], "builtin_potential_s": round(r["builtin_s"], 3),
                   "potentialFoam_s": round(r["foam_s"], 3),
                   "ratio": round(r["builtin_s"] / r["foam_s"], 3),
                   "builtin_potential_cpu_s": round(r["builtin_cpu_s"], 3),
                   "potentialFoam_cpu_s": round(r["foam_exec_s"], 3),
                   "cpu_ratio": round(r["builtin_cpu_s"] / r["foam_exec_s"], 3)}
    sizes = [float(s) for s in args.sizes.split(",") if s.strip()]
    if sizes:
        simple_foam(domain, args, sizes)
    print("SUMMARY " + " ".join(f"{k}={v}" for k, v in summary.items()))


def simple_foam(domain, args, sizes):
    """The simpleFoam table (see the module docstring)."""
    print(f"tandem piers {domain.length:g} x {domain.width:g} m, inlet {domain.inlet_speed} m/s, "
          f"kOmegaSST, {args.iterations} iterations, {args.threads} thread(s)")
    print(f"{'mesh':>5} {'near':>5} {'cells':>7} {'gmsh+g2F':>9} {'simpleFoam':>10} "
          f"{'convert':>8} {'OF total':>8} {'OF peak':>8} {'averaged':>8} {'child RSS MB':>12} "
          f"{'builtin s':>9} {'b peak':>7} {'ratio':>7}")
    with tempfile.TemporaryDirectory(prefix="bench_openfoam_") as tmp:
        for ms in sizes:
            ns = SIZES.get(ms, ms / 10)
            t0 = time.perf_counter()
            flow = run_openfoam(domain, Path(tmp) / f"case_{ms:g}", ms, near_size=ns,
                                iterations=args.iterations, average_last=args.average_last,
                                threads=args.threads)
            total = time.perf_counter() - t0
            sec = flow.metadata["seconds"]
            rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
            print(f"{ms:5g} {ns:5g} {flow.metadata['cells']:7d} {sec['mesh']:9.2f} "
                  f"{sec['simpleFoam']:10.2f} {sec['conversion']:8.2f} {total:8.2f} "
                  f"{flow.speed.max():8.3f} {flow.metadata['averaged']!s:>8} {rss:12.0f}",
                  end="", flush=True)
            bt, bpeak = (None, None) if args.no_builtin else bench_builtin(domain, ms, ns)
            if bt is None:
                print(f" {'n/a':>9} {'n/a':>7} {'n/a':>7}")
            else:
                print(f" {bt:9.2f} {bpeak:7.3f} {total / bt:7.1f}", flush=True)


if __name__ == "__main__":
    main()
