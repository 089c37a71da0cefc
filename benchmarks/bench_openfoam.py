"""OpenFOAM (simpleFoam, k-ω SST, fixed iterations) against the builtin solver.

The paper's tandem domain (D = 2 m, Lu 15D, L 3D, Ld 46D, W 30D, 1.2 m/s) at three mesh
resolutions. Prints cells, seconds per stage, the OpenFOAM/builtin time ratio, the peak speed
and the peak resident memory of the OpenFOAM child processes.

    python benchmarks/bench_openfoam.py [--iterations 1000] [--threads 1] [--sizes 2,1,0.5]
                                        [--no-builtin]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from cfd.builtin import solve_builtin
from cfd.geometry import tandem_piers
from cfd.openfoam import openfoam_available, run_openfoam

#: (mesh_size, near_size) in metres: about 5k, 20k and 90k cells on the paper's domain.
SIZES = {2.0: 0.2, 1.0: 0.1, 0.5: 0.05}


def bench_builtin(domain, mesh_size, near_size):
    """Seconds and peak speed of the builtin solver (calibrated wake) at this mesh size."""
    t0 = time.perf_counter()
    flow = solve_builtin(domain, mesh_size=mesh_size, near_size=near_size)
    return time.perf_counter() - t0, float(flow.speed.max())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=1000)
    ap.add_argument("--average-last", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sizes", default=",".join(str(s) for s in SIZES))
    ap.add_argument("--no-builtin", action="store_true", help="skip the builtin solver")
    args = ap.parse_args()
    if not openfoam_available():
        raise SystemExit("OpenFOAM not installed (apt-get install -y openfoam)")
    domain = tandem_piers()
    print(f"tandem piers {domain.length:g} x {domain.width:g} m, inlet {domain.inlet_speed} m/s, "
          f"kOmegaSST, {args.iterations} iterations, {args.threads} thread(s)")
    print(f"{'mesh':>5} {'near':>5} {'cells':>7} {'gmsh+g2F':>9} {'simpleFoam':>10} "
          f"{'convert':>8} {'OF total':>8} {'OF peak':>8} {'averaged':>8} {'child RSS MB':>12} "
          f"{'builtin s':>9} {'b peak':>7} {'ratio':>7}")
    with tempfile.TemporaryDirectory(prefix="bench_openfoam_") as tmp:
        for ms in (float(s) for s in args.sizes.split(",")):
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
