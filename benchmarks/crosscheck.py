"""Calibration of the builtin wake on the training layouts, report on the validation layouts.

The references are the stored time-averaged URANS fields of `cfd.references.LAYOUTS`
(data/references/, `snakemake -c2 references` makes them). The protocol:

1. ``fit``: every knob of `cfd.builtin.WakeParams` (cd, k_width, x_origin, near_factor,
   near_length, ambient_nu, follow_flow, shelter_power, and the separated near wake's
   bubble, bubble_length, bubble_width, bubble_edge) is fitted on the TRAINING layouts only
   (`training_names`; `Training` refuses any other layout): potential flow and a coarse
   grid (`GRID`), then Nelder–Mead from the best grid point, maximizing the
   mean over the training layouts of

       0.25·(IoU + min IoU over vmax ±4 %) on the m5 grid
       + 0.1·(IoU + min IoU over vmax ±4 %) on the m1 grid − 0.5·RMSE/U∞
       + 0.5·(share of builtin-planned paths flyable on the reference)
       − (mean travel-time ratio − 1),

   each builtin solve on the reference's own mesh (`cfd.builtin.BuiltinSolver`: meshing, FV
   geometry and LU once per layout). ``refine`` then moves one knob at a time (`REFINE`)
   from that best. Prints the constants for `CALIBRATED_WAKE`.
2. ``report``: the metrics of `pierpath.app.references.crosscheck_layout` (IoU, its minimum
   over vmax ±4 %, RMSE, plan on the builtin / fly on the reference, timings) for the given
   wake on every layout, training and validation apart, against the targets of issue 14.
3. ``ceiling``: a diagnostic, not a calibration: the same search with the VALIDATION layouts
   as its objective, so the model's best reach on them when nothing is held out.

    python benchmarks/crosscheck.py fit [--evals 150]
    python benchmarks/crosscheck.py refine
    python benchmarks/crosscheck.py ceiling [--evals 80]   # diagnostic: fitted on validation
    python benchmarks/crosscheck.py report [--wake calibrated|textbook|potential|no-bubble]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from cfd.builtin import CALIBRATED_WAKE, BuiltinSolver, WakeParams
from cfd.crosscheck import compare_grids
from cfd.references import BAND, LAYOUTS, planning_grids, read_reference
from pierpath.app.references import REFERENCES, crosscheck_layout, fly_on_reference, reference_mesh
from pierpath.ground.files import write_text_atomic

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).resolve().parent / "out"
KNOBS = ("cd", "k_width", "x_origin", "near_factor", "near_length", "ambient_nu", "bubble",
         "bubble_length", "bubble_width", "bubble_edge", "shelter_power")
LOWER = np.array([0.02, 0.05, 0.25, 0.2, 0.1, 0.0, 0.0, 0.6, 0.5, 0.03, 0.0])
UPPER = np.array([1.5, 1.0, 8.0, 8.0, 6.0, 0.1, 1.2, 2.0, 1.5, 0.4, 4.0])
#: The fit before the near-wake bubble (straight Gaussian wakes with a near-wake displacement
#: factor, fitted on the same training layouts), for the report's comparison.
PREVIOUS_WAKE = WakeParams(cd=0.142, k_width=0.284, x_origin=3.8865, near_factor=3.9959,
                           near_length=2.997, follow_flow=True, ambient_nu=0.0019)
#: Targets on the validation layouts (issue 14).
TARGETS = {"iou": 0.85, "iou_band_min": 0.75, "share_flyable": 0.95, "mean_time_ratio": 1.05,
           "speed_ratio": 50.0}


def _metrics(g_ref, g_cand, vmax):
    r = compare_grids(g_ref, g_cand, vmax)
    band = [compare_grids(g_ref, g_cand, vmax * (1 + b))["iou"] for b in BAND]
    return {"iou": r["iou"], "band_min": min(band), "rmse": r["rmse"]}


def training_names() -> list[str]:
    """The layouts the fit may see: those of role "training" in `cfd.references.LAYOUTS`."""
    return [n for n, lay in LAYOUTS.items() if lay.role == "training"]


class Training:
    """The training layouts' references and builtin solvers (one mesh each); any layout not
    of role `role` ("training" unless asked otherwise) is refused, so no validation layout
    can enter the fit. Only `ceiling` asks for "validation"."""

    def __init__(self, names, work, role: str = "training"):
        others = [n for n in names if n not in LAYOUTS or LAYOUTS[n].role != role]
        if others:
            raise ValueError(f"fit: not {role} layouts: {', '.join(others)}")
        self.names, self.refs, self.solvers = list(names), {}, {}
        for name in names:
            lay = LAYOUTS[name]
            self.refs[name], _, prov = read_reference(ROOT / REFERENCES, name, symmetrize=True)
            msh = reference_mesh(lay, prov, Path(work) / f"{name}.msh", ROOT / REFERENCES)
            self.solvers[name] = BuiltinSolver(lay.domain(), msh_path=msh)
        self.evaluations = 0

    def evaluate(self, wake):
        self.evaluations += 1
        out = {}
        for name in self.names:
            lay = LAYOUTS[name]
            grids = planning_grids(self.solvers[name].solve(wake), lay)
            out[name] = {k: _metrics(self.refs[name][k], grids[k], lay.vmax) for k in grids}
            fly = fly_on_reference(grids["m5"], self.refs[name]["m5"], lay.vmax)
            out[name]["fly"] = {"share_flyable": fly["share_flyable"],
                                "mean_time_ratio": fly["mean_time_ratio"]}
        return out


def score(results) -> float:
    """The fit objective (see the module docstring): larger is better."""
    vals = []
    for name, r in results.items():
        u = LAYOUTS[name].inlet_speed
        fly = r["fly"]
        ratio = fly["mean_time_ratio"] if fly["mean_time_ratio"] is not None else 2.0
        vals.append(0.25 * (r["m5"]["iou"] + r["m5"]["band_min"])
                    + 0.1 * (r["m1"]["iou"] + r["m1"]["band_min"]) - 0.5 * r["m1"]["rmse"] / u
                    + 0.5 * fly["share_flyable"] - (ratio - 1.0))
    return float(np.mean(vals))


def _to_z(wake):
    x = np.array([getattr(wake, k) for k in KNOBS])
    p = np.clip((x - LOWER) / (UPPER - LOWER), 1e-3, 1 - 1e-3)
    return np.log(p / (1 - p))


def _from_z(z, base):
    x = LOWER + (UPPER - LOWER) / (1 + np.exp(-z))
    return replace(base, **{k: float(round(v, 4)) for k, v in zip(KNOBS, x, strict=True)})


#: The coarse grid of the fit's first stage (the other knobs at the start's values): the far
#: wake's drag coefficient (the fixed URANS set-up's single pier has Cd 0.84, the legacy one
#: 0.13, so the start's value is not trusted), the separated near wake's length and the
#: shelter's exponent. A first grid on the same training set (C_D 0.3/0.6/0.9, bubble 0.8/1,
#: bubble_length 0.9/1.3, near_factor 1/2: best 1.020 at 0.6, 1, 1.3, 1) fixed the start's
#: bubble 1 and near_factor 1 (benchmarks/README.md).
GRID = {"cd": (0.4, 0.6, 0.8), "bubble_length": (1.3, 1.6), "shelter_power": (1.0, 2.0)}
#: The fit's start: the bubble and near-wake displacement of the first grid's best.
START = {"bubble": 1.0, "near_factor": 1.0}


def fit(args):
    names = training_names()
    summary = _search(Training(names, OUT / "meshes"), args)
    write_text_atomic(OUT / "wake_fit.json", json.dumps(summary, indent=1) + "\n")


def ceiling(args):
    """The model's ceiling, a diagnostic only: the same search as `fit`, its objective the
    VALIDATION layouts themselves. No constant of it is used anywhere; it shows how far the
    potential-plus-wake model can reach on those layouts when nothing is held out (if even
    this misses issue 14's targets, the model, not the protocol, is the limit)."""
    names = [n for n, lay in LAYOUTS.items() if lay.role == "validation"]
    summary = _search(Training(names, OUT / "meshes", role="validation"), args)
    summary["note"] = ("fitted on the validation layouts: a ceiling of the model class, "
                       "not a calibration")
    write_text_atomic(OUT / "wake_ceiling.json", json.dumps(summary, indent=1) + "\n")
    rows = [crosscheck_layout(name, ROOT / REFERENCES, WakeParams(**summary["best"]),
                              OUT / "meshes") for name in names]
    _print_rows(rows, "validation", "ceiling")
    _print_targets(rows)


def _search(train, args) -> dict:
    """Potential flow, the coarse `GRID`, then Nelder–Mead from its best, on `train`'s
    layouts; the summary of every stage (best: the WakeParams fields)."""
    names = train.names
    summary = {"training": names, "runs": [], "grid": []}
    start = (replace(CALIBRATED_WAKE, **START) if args.start is None
             else WakeParams(**json.loads(args.start)))
    # stage 1: potential flow and a coarse grid of wake strengths, training layouts only
    s0 = score(train.evaluate(None))
    summary["grid"].append({"wake": None, "score": s0})
    print(f"potential flow: score {s0:.4f}", flush=True)
    best_all = [s0, None]
    for values in itertools.product(*GRID.values()):
        w = replace(start, **dict(zip(GRID, values, strict=True)))
        s = score(train.evaluate(w))
        summary["grid"].append({"wake": asdict(w), "score": s})
        print(f"grid {dict(zip(GRID, values, strict=True))}: score {s:.4f}", flush=True)
        if s > best_all[0]:
            best_all = [s, w]
    print(f"grid best: {best_all[0]:.4f} {best_all[1]}", flush=True)
    follows = () if best_all[1] is None or args.evals == 0 else (best_all[1].follow_flow,)
    start = best_all[1]
    for follow in follows:
        base = replace(start, follow_flow=follow)
        best = [score(train.evaluate(base)), base]

        def objective(z, base=base, best=best):
            w = _from_z(z, base)
            s = score(train.evaluate(w))
            if s > best[0]:
                best[:] = [s, w]
                print(f"  evaluation {train.evaluations}: score {s:.4f} {w}", flush=True)
            return -s

        t0 = time.perf_counter()
        minimize(objective, _to_z(base), method="Nelder-Mead",
                 options={"maxfev": args.evals, "xatol": 1e-3, "fatol": 1e-5})
        run = {"follow_flow": follow, "score": best[0], "wake": asdict(best[1]),
               "seconds": time.perf_counter() - t0}
        print(f"follow_flow={follow}: score {best[0]:.4f} ({run['seconds']:.0f} s): {best[1]}",
              flush=True)
        summary["runs"].append(run)
        if best_all is None or best[0] > best_all[0]:
            best_all = best
    summary["best"] = None if best_all[1] is None else asdict(best_all[1])
    summary["evaluations"] = train.evaluations
    for name, r in train.evaluate(best_all[1]).items():
        print(f"  {name:<16} m5 IoU {r['m5']['iou']:.3f} min±4% {r['m5']['band_min']:.3f} | "
              f"m1 IoU {r['m1']['iou']:.3f} min±4% {r['m1']['band_min']:.3f} | "
              f"RMSE {r['m1']['rmse']:.3f}")
    OUT.mkdir(parents=True, exist_ok=True)
    return summary


#: The last stage: one knob at a time from the Nelder–Mead best (whose steps stall on the
#: piecewise-constant IoU terms): the bubble's edge thickness and width, then sheltering.
REFINE = {"bubble_edge": (0.03, 0.05, 0.07, 0.1, 0.2), "bubble_width": (0.7, 0.8, 0.9, 1.0),
          "shelter": (True, False)}


def refine(args):
    """Coordinate search over `REFINE` from the stored fit's best (training layouts only);
    the stored fit (benchmarks/out/wake_fit.json) gets the ``refine`` stage and a new best."""
    path = OUT / "wake_fit.json"
    summary = json.loads(path.read_text())
    train = Training(training_names(), OUT / "meshes")
    best = WakeParams(**summary["best"])
    best_score = score(train.evaluate(best))
    stage = []
    for knob, values in REFINE.items():
        base = best
        for value in values:
            w = replace(base, **{knob: value})
            s = score(train.evaluate(w))
            stage.append({"knob": knob, "value": value, "score": s})
            print(f"{knob} = {value}: score {s:.4f}", flush=True)
            if s > best_score + 1e-9:
                best_score, best = s, w
    summary["refine"] = {"grid": REFINE, "evaluations": stage, "score": best_score}
    summary["best"] = asdict(best)
    print(f"refined: score {best_score:.4f} {best}", flush=True)
    write_text_atomic(path, json.dumps(summary, indent=1) + "\n")


def report(args):
    wake = {"calibrated": CALIBRATED_WAKE, "textbook": WakeParams(), "potential": None,
            "no-bubble": PREVIOUS_WAKE}[args.wake]
    rows = [crosscheck_layout(name, ROOT / REFERENCES, wake, OUT / "meshes")
            for name in LAYOUTS]
    for role in ("training", "validation"):
        _print_rows(rows, role, args.wake)
    _print_targets(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    write_text_atomic(OUT / f"crosscheck_{args.wake}.json",
                      json.dumps(rows, indent=1, default=float) + "\n")


def _print_rows(rows, role, label):
    print(f"{role} ({label}):")
    for r in (r for r in rows if r["role"] == role):
        g5, g1 = r["grids"]["m5"], r["grids"]["m1"]
        fly = g5["fly"]
        print(f"  {r['layout']:<16} m5 IoU {g5['iou']:.3f} min±4% {g5['iou_band_min']:.3f} | "
              f"m1 IoU {g1['iou']:.3f} min±4% {g1['iou_band_min']:.3f} | RMSE "
              f"{g5['rmse']:.3f} | fly {fly['n_flyable']}/{fly['n_pairs']} ratio "
              f"{fly['mean_time_ratio'] or float('nan'):.3f} | {r['speed_ratio'] or 0:.0f}×")


def _print_targets(rows):
    """The validation layouts' figures against issue 14's `TARGETS`."""
    val = [r for r in rows if r["role"] == "validation"]
    if val:
        fl = sum(r["grids"]["m5"]["fly"]["n_flyable"] for r in val)
        n = sum(r["grids"]["m5"]["fly"]["n_pairs"] for r in val)
        ratios = [p["ratio"] for r in val for p in r["grids"]["m5"]["fly"]["pairs"]
                  if p["ratio"] is not None]
        print(f"validation: IoU ≥ {TARGETS['iou']} in "
              f"{sum(r['grids']['m5']['iou'] >= TARGETS['iou'] for r in val)}/{len(val)}, "
              f"min±4% ≥ {TARGETS['iou_band_min']} in "
              f"{sum(r['grids']['m5']['iou_band_min'] >= TARGETS['iou_band_min'] for r in val)}"
              f"/{len(val)}, flyable {fl}/{n}, mean time ratio "
              f"{np.mean(ratios) if ratios else float('nan'):.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="fit the wake knobs on the training layouts")
    f.add_argument("--evals", type=int, default=150, help="Nelder-Mead evaluations per run")
    f.add_argument("--start", help="WakeParams fields as JSON to start from (default: "
                   "CALIBRATED_WAKE with START)")
    c = sub.add_parser("ceiling", help="diagnostic: the same search fitted on the validation "
                       "layouts themselves (the model's best reach there, not a calibration)")
    c.add_argument("--evals", type=int, default=150, help="Nelder-Mead evaluations")
    c.add_argument("--start", help="WakeParams fields as JSON to start from")
    sub.add_parser("refine", help="one knob at a time (REFINE) from the stored fit's best")
    r = sub.add_parser("report", help="every layout's metrics for one wake")
    r.add_argument("--wake", choices=("calibrated", "textbook", "potential", "no-bubble"),
                   default="calibrated")
    args = ap.parse_args()
    {"fit": fit, "ceiling": ceiling, "refine": refine, "report": report}[args.command](args)


if __name__ == "__main__":
    main()
