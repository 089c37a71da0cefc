"""Tables of a scenario's runs beside the paper's (Tables 1-6), with the exact references.

Metrics per planner over its trials (the paper's four rows first). Every mean is over all the
planner's trials unless the cell says ``n=k of N`` (e.g. a travel time, over the trials that
can be flown), and carries the standard deviation over those trials (``± SD``):

- optimal path length: the shortest path any trial found (obstacle-free paths; as in the
  paper, a flow-blind path that crosses strong current still counts here, and the cell then
  says it breaks the paper's rule and gives the shortest rule-abiding one, if any);
- average path length, average iteration (the convergence iteration: first iteration whose best
  cost equals the run's final best), inflection points;
- iterations to within 2% of the exact min E: the first iteration whose best path's E is at
  most 1.02·E*, mean over the trials that get there, with the share that never does;
- success rate against a named rule: the paper's (a path, obstacle-free, no segment the
  paper's Algorithm 2 forbids) and, with a current and vmax, flyable (every move flyable,
  finite travel time), for every planner, flow-blind ones included;
- segments infeasible under the paper's rule, travel time (over the trials that can be
  flown) and travel time over the exact fastest path's (the fastest order, for a tour);
- length gap: (length − L*) / L*, %; fitness gap: (E − E*) / E*, %, with E = ω1·D + ω2·S
  recomputed with the scenario's weights. L* and E* are the optima under the rule the planner
  obeys: the flow rule for the flow-aware planners (the physics rule's optima for a planner
  with its own physics rule, `gam-physics`, on a task of the paper's rule), none for the
  flow-blind GAs (their paths may cross strong current, so the rule-abiding optimum is no
  bound for them). Both gaps are
  over the trials whose path keeps the rule its planner obeys (`obeys_rule`): a path that
  breaks it is no longer bounded by that optimum, and its gap could be negative. A tour's E
  is the sum of its legs' E (the order's cost) and E* the Held-Karp minimum over exact min-E
  legs.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planning.algorithms import WITHIN_SHARE
from planning.evolution import first_within
from planning.registry import BEYOND_PAPER, BY_NAME, LABELS

PAPER_TABLES = Path(__file__).resolve().parent.parent / "config" / "paper_tables.csv"
PAPER_COLUMN = {"ga": "conventional_ga", "improved-ga": "improved_ga", "gam": "gam",
                "ga+ga": "conventional_ga", "ga+improved-ga": "improved_ga",
                "tsp-gam+gam": "gam"}
METRIC_LABELS = {
    "traversal_order": "Traversal order",
    "optimal_path_length_m": "Optimal path length (m)",
    "average_path_length_m": "Average path length (m)",
    "average_iteration": "Average iteration",
    "inflection_points": "Inflection points",
    "first_at_best_length": "Iteration from which the best length holds",
    "first_at_best_cost": "First iteration at the final own cost",
    "iterations_to_2pct": "Iterations to within 2% of exact min E (never: share)",
    "success_rate": "Success rate, paper's rule (no obstacle, no Algorithm 2 breach)",
    "flyable_rate": "Success rate, flyable (every move flyable, finite travel time)",
    "infeasible_segments": "Segments infeasible under the paper's rule",
    "travel_time_s": "Travel time in the current (s)",
    "travel_time_ratio": "Travel time ÷ exact fastest's (×)",
    "length_gap_pct": "Length gap to exact shortest under its rule (%)",
    "fitness_gap_pct": "Fitness gap to exact min E under its rule (%)",
}
DECIMALS = {"optimal_path_length_m": 2, "average_path_length_m": 2, "average_iteration": 1,
            "inflection_points": 1, "first_at_best_length": 1, "first_at_best_cost": 1,
            "iterations_to_2pct": 1, "success_rate": 2, "flyable_rate": 2,
            "infeasible_segments": 1, "travel_time_s": 2, "travel_time_ratio": 2,
            "length_gap_pct": 2, "fitness_gap_pct": 2}


def load_paper_tables(path=PAPER_TABLES) -> dict:
    """{(scenario, metric): {column: value string}} from the paper's tables."""
    out = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            out[(row["scenario"], row["metric"])] = row
    return out


def cost_of(record: dict, weights) -> float:
    """E = ω1·D + ω2·S of a run record, with the scenario's weights (Eq. 5); a tour's E is the
    sum of its legs' (the order's cost)."""
    legs = record.get("legs")
    if legs and all(leg.get("length_m") is not None for leg in legs):
        return float(sum(cost_of(leg, weights) for leg in legs))
    return weights[0] * record["length_m"] + weights[1] * record["smoothness"]


def feasible(record: dict) -> bool:
    """A record's verdict under the paper's rule (``paper_rule_feasible``)."""
    return bool(record.get("paper_rule_feasible"))


def obeys_rule(record: dict) -> bool:
    """A record's path keeps the flow rule its planner obeyed (``flow_rule``: paper, physics;
    None, a flow-blind run: every path does), so the optimum under that rule bounds it."""
    rule = record.get("flow_rule")
    if rule == "physics":
        return record.get("flyable") is True
    if rule == "paper":
        return feasible(record)
    return True


def infeasible_segments(record: dict) -> list:
    """The segments the paper's rule forbids in a record's path."""
    return list(record.get("paper_rule_infeasible_segments") or [])


def marked(record: dict) -> bool:
    """Infeasible under the paper's rule, or not flyable: drawn apart in the figures."""
    return not feasible(record) or record.get("flyable") is False


def best_runs(runs: list[dict]) -> dict[str, dict]:
    """Per algorithm, the trial to draw: the shortest feasible path, else the shortest path."""
    best = {}
    for r in sorted(runs, key=lambda r: (r["algorithm"], r["trial"])):
        if not r.get("path"):
            continue
        key = (not feasible(r), r["length_m"], r["trial"])
        if r["algorithm"] not in best or key < best[r["algorithm"]][0]:
            best[r["algorithm"]] = (key, r)
    return {alg: r for alg, (key, r) in best.items()}


def _order_label(order) -> str:
    return "".join(f"P{i + 1}" for i in order)


def _spread(values, total: int) -> dict:
    """Mean, SD (ddof 1; 0 for one value), min, max and n of `values`, `total` the trials."""
    x = np.asarray(values, dtype=float)
    return {"n": len(x), "of": int(total), "mean": float(x.mean()),
            "sd": float(x.std(ddof=1)) if len(x) > 1 else 0.0,
            "min": float(x.min()), "max": float(x.max())}


def iterations_to_near(history, reference: float, initial: float | None = None) -> int | None:
    """First iteration whose best E is within `planning.algorithms.WITHIN_SHARE` of
    `reference` (1-based over `history`; 0 when the `initial` population's best already is);
    None if never or without a history. The runs' own ``within_2pct_e`` is the same measure
    (`planning.algorithms.within_iteration`)."""
    if not history:
        return None
    return first_within(history, initial, reference, WITHIN_SHARE)


def references_for(algorithm: str, exact: dict, blind: dict | None,
                   physics: dict | None = None) -> dict:
    """The exact references under the rule `algorithm` obeys (see the module docstring):
    ``blind`` for a flow-blind planner, ``physics`` (the optima under the physics rule) for
    one with its own physics rule, when given; ``exact`` otherwise."""
    planner = BY_NAME.get(algorithm)
    if blind and planner is not None and not planner.flow_aware:
        return blind
    if physics and planner is not None and planner.rule == "physics":
        return physics
    return exact


def summarize(runs: list[dict], exact: dict[str, dict], weights, flow: bool = False,
              blind: dict | None = None, physics: dict | None = None) -> dict:
    """The metrics of one planner's trials (`flow`: the task has a current and a vmax, so a
    path without a finite travel time is unreachable). The values are means (or the given
    statistic); ``spread[metric]`` has n, SD, min and max; ``text[metric]`` the table cell."""
    n = len(runs)
    with_path = [r for r in runs if r.get("path")]
    lengths = np.array([r["length_m"] for r in with_path])
    out = {"trials": n, "spread": {}, "text": {}, "values": {}}
    algorithm = runs[0]["algorithm"] if runs else ""
    refs = references_for(algorithm, exact, blind, physics)

    def mean_of(metric, values):
        values = [v for v in values if v is not None]
        if values:
            out["values"][metric] = [float(v) for v in values]
            out["spread"][metric] = _spread(values, n)
            out[metric] = out["spread"][metric]["mean"]

    if "order" in (runs[0] if runs else {}):
        orders = Counter(_order_label(r["order"]) for r in runs)
        top, count = min(orders.items(), key=lambda kv: (-kv[1], kv[0]))
        out["traversal_order"] = top
        out["text"]["traversal_order"] = top if count == n else f"{top} ({count} of {n})"
    if with_path:
        shortest = min(with_path, key=lambda r: (r["length_m"], not feasible(r),
                                                    r["trial"]))
        out["optimal_path_length_m"] = float(shortest["length_m"])
        text = f"{shortest['length_m']:.2f}"
        if not feasible(shortest):
            ok = [r["length_m"] for r in with_path if feasible(r)]
            text += " (breaks the paper's rule; " + (f"shortest feasible {min(ok):.2f})" if ok
                                                  else "no trial feasible)")
        out["text"]["optimal_path_length_m"] = text
        mean_of("average_path_length_m", lengths)
        mean_of("inflection_points", [r["inflections"] for r in with_path])
        mean_of("infeasible_segments", [len(infeasible_segments(r)) for r in with_path])
        times = [r["travel_time_s"] for r in with_path
                 if r.get("travel_time_s") is not None and math.isfinite(r["travel_time_s"])]
        if times:
            mean_of("travel_time_s", times)
            fastest = exact.get("exact-time", {}).get("travel_time_s")
            if fastest:
                mean_of("travel_time_ratio", [t / fastest for t in times])
        elif flow:
            out["travel_time_s"] = "unreachable"
        bounded = [r for r in with_path if obeys_rule(r)]
        if "exact" in refs:
            ref = refs["exact"]["length_m"]
            mean_of("length_gap_pct", [(r["length_m"] - ref) / ref * 100 for r in bounded])
        if "exact-fitness" in refs:
            ref = cost_of(refs["exact-fitness"], weights)
            mean_of("fitness_gap_pct", [(cost_of(r, weights) - ref) / ref * 100
                                        for r in bounded])
    mean_of("average_iteration", [r.get("converged_iteration") for r in runs])
    measures = [r.get("convergence") or {} for r in runs]
    mean_of("first_at_best_length", [m.get("best_length") for m in measures])
    mean_of("first_at_best_cost", [m.get("best_cost") for m in measures])
    # within 2% of E*: over the trials whose path keeps its planner's rule, as the gaps
    # (a path that breaks it may lie below E*); a trial without a path never gets there
    kept = [(r, m) for r, m in zip(runs, measures, strict=True)
            if not r.get("path") or obeys_rule(r)]
    if "exact-fitness" in refs and kept:
        ref = cost_of(refs["exact-fitness"], weights)
        reached = [iterations_to_near(r.get("fitness_history"), ref,
                                      initial=m.get("initial_fitness")) for r, m in kept]
        out["never_near_share"] = sum(v is None for v in reached) / len(kept)
        mean_of("iterations_to_2pct", reached)
        never = f"never: {sum(v is None for v in reached)}/{len(kept)}"
        if "iterations_to_2pct" in out:
            out["text"]["iterations_to_2pct"] = f"{_cell('iterations_to_2pct', out)}; {never}"
        else:
            out["iterations_to_2pct"] = None
            out["text"]["iterations_to_2pct"] = never
    ok = sum(feasible(r) for r in runs)
    out["success_rate"] = ok / n if runs else 0.0
    out["text"]["success_rate"] = f"{100 * out['success_rate']:.0f}% ({ok}/{n})"
    if flow and runs:
        fly = sum(r.get("flyable") is True for r in runs)
        out["flyable_rate"] = fly / n
        out["text"]["flyable_rate"] = f"{100 * out['flyable_rate']:.0f}% ({fly}/{n})"
    return out


def _cell(metric: str, summary: dict) -> str:
    """``mean ± SD``, with ``(n=k of N)`` when the mean is over fewer than all trials."""
    spread = summary["spread"][metric]
    d = DECIMALS.get(metric, 2)
    text = f"{spread['mean']:.{d}f} ± {spread['sd']:.{d}f}"
    if spread["n"] < spread["of"]:
        text += f" (n={spread['n']} of {spread['of']})"
    return text


def cell_text(metric: str, summary: dict) -> str:
    """A planner's table cell for `metric`."""
    if metric in summary.get("text", {}):
        return summary["text"][metric]
    if metric in summary.get("spread", {}):
        return _cell(metric, summary)
    return format_metric(metric, summary.get(metric))


#: With at least this many trials per planner the tables add 95% intervals and rank tests.
STATS_MIN_TRIALS = 30
STATS_METRICS = (("converged_iteration", "Average iteration"),
                 ("inflections", "Inflection points"), ("length_m", "Path length (m)"))
PROPOSED = ("gam", "tsp-gam+gam")


def statistics(runs_by_algorithm: dict[str, list[dict]]) -> list[dict]:
    """Mean ± 95% t-interval per planner and metric, and the two-sided Mann-Whitney U test
    (scipy.stats.mannwhitneyu) of the proposed planner (GAM / TSP-GAM+GAM) against each
    baseline; empty unless every planner has at least STATS_MIN_TRIALS trials."""
    if not runs_by_algorithm or min(len(r) for r in runs_by_algorithm.values()) < STATS_MIN_TRIALS:
        return []
    from scipy import stats  # only here: its import costs a report job about half a second

    proposed = next((a for a in PROPOSED if a in runs_by_algorithm), None)
    rows = []
    for metric, label in STATS_METRICS:
        values = {alg: np.array([r[metric] for r in runs if r.get(metric) is not None], float)
                  for alg, runs in runs_by_algorithm.items()}
        for alg, x in values.items():
            if len(x) < 2:
                continue
            half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
            row = {"metric": metric, "label": label, "algorithm": alg, "n": len(x),
                   "mean": float(x.mean()), "ci95": float(half), "p_vs_proposed": None}
            if proposed and alg != proposed and len(values[proposed]) >= 2:
                if np.ptp(np.concatenate([x, values[proposed]])) == 0:
                    row["p_vs_proposed"] = 1.0
                else:
                    row["p_vs_proposed"] = float(stats.mannwhitneyu(
                        values[proposed], x, alternative="two-sided").pvalue)
            rows.append(row)
    return rows


def format_metric(metric: str, value) -> str:
    """A metric's value as the tables print it."""
    if value is None:
        return "–"
    if isinstance(value, str):
        return value
    if metric in ("success_rate", "flyable_rate"):
        return f"{100 * value:.0f}%"
    return f"{value:.{DECIMALS.get(metric, 2)}f}"


def _verdicts(rec: dict) -> str:
    """A record's two verdicts as the tables print them."""
    paper = "feasible" if rec.get("paper_rule_feasible") else "infeasible"
    fly = rec.get("flyable")
    return paper + ("" if fly is None else " · " + ("flyable" if fly else "not flyable"))


@dataclass
class ScenarioTable:
    """A scenario's table: planner rows beside the paper's, and the exact references
    (``exact`` under the flow rule, ``blind`` without it, for the flow-blind planners,
    ``physics`` under the physics rule, for the planners with their own physics rule)."""

    scenario: str
    title: str
    table_number: int | None
    algorithms: list[str]
    ours: dict
    paper: dict
    exact: dict
    stats: list
    unsolved: list
    blind: dict = field(default_factory=dict)
    measures: list = field(default_factory=list)
    physics: dict = field(default_factory=dict)

    def _physics_differs(self) -> bool:
        """The physics rule's optima differ from the task rule's (else the table shows one)."""
        return any(alg not in self.exact
                   or not math.isclose(rec["fitness"], self.exact[alg]["fitness"])
                   or not math.isclose(rec["length_m"], self.exact[alg]["length_m"])
                   for alg, rec in self.physics.items())

    def metrics(self) -> list[str]:
        """The rows to show: the paper's metrics first, then ours, each if any planner has it."""
        present = {m for summary in self.ours.values() for m in summary}
        return [m for m in METRIC_LABELS if m in present]

    def _references(self):
        """(label, record, without the flow rule) of every exact reference, the flow-blind
        ones after."""
        rows = [(LABELS.get(alg, alg), rec, False) for alg, rec in self.exact.items()]
        rows += [(f"{LABELS.get(alg, alg)}, no flow rule", rec, True)
                 for alg, rec in self.blind.items()]
        if self._physics_differs():
            rows += [(f"{LABELS.get(alg, alg)}, physics rule", rec, False)
                     for alg, rec in self.physics.items()]
        return rows

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(["scenario", "metric", "algorithm", "paper", "ours", "sd", "n", "min",
                         "max"])
        for metric in self.metrics():
            for alg in self.algorithms:
                paper = self.paper.get(metric, {}).get(PAPER_COLUMN.get(alg, ""), "")
                summary = self.ours[alg]
                spread = summary.get("spread", {}).get(metric)
                extra = ["", "", "", ""] if spread is None else [
                    format_metric(metric, spread["sd"]), spread["n"],
                    format_metric(metric, spread["min"]), format_metric(metric, spread["max"])]
                writer.writerow([self.scenario, metric, alg, paper,
                                 format_metric(metric, summary.get(metric)), *extra])
        for label, rec, _ in self._references():
            name = label.replace(" ", "_").replace(",", "")
            writer.writerow([self.scenario, "exact_length_m", name, "",
                             f"{rec['length_m']:.2f}"])
            writer.writerow([self.scenario, "exact_fitness", name, "", f"{rec['fitness']:.4f}"])
            if rec.get("travel_time_s") is not None:
                writer.writerow([self.scenario, "exact_travel_time_s", name, "",
                                 f"{rec['travel_time_s']:.2f}"])
            if rec.get("order") is not None:
                writer.writerow([self.scenario, "exact_traversal_order", name, "",
                                 _order_label(rec["order"])])
        for alg in self.unsolved:
            writer.writerow([self.scenario, "exact_length_m", alg, "", "no feasible path"])
        for row in self.stats:
            writer.writerow([self.scenario, f"{row['metric']}_mean_ci95", row["algorithm"], "",
                             f"{row['mean']:.3f} ± {row['ci95']:.3f}"])
            if row["p_vs_proposed"] is not None:
                writer.writerow([self.scenario, f"{row['metric']}_mannwhitney_p",
                                 row["algorithm"], "", f"{row['p_vs_proposed']:.3g}"])
        return buf.getvalue()

    def summary(self) -> dict:
        """Machine-readable summary: our metrics per planner, the exact references, the text."""
        keys = ("length_m", "fitness", "inflections", "travel_time_s", "order",
                "paper_rule_feasible", "flyable")

        def pick(records):
            return {alg: {k: rec.get(k) for k in keys} for alg, rec in records.items()}

        out = {"scenario": self.scenario, "title": self.title, "table": self.table_number,
               "algorithms": self.algorithms, "ours": self.ours, "exact": pick(self.exact),
               "exact_no_flow_rule": pick(self.blind), "unsolved": self.unsolved,
               "markdown": self.to_markdown(), "csv": self.to_csv()}
        if self._physics_differs():          # as in the table: only where they differ
            out["exact_physics_rule"] = pick(self.physics)
        return out

    def _reference_notes(self) -> list[str]:
        """The notes naming the planners whose gaps are to other optima than the task rule's."""
        notes = []
        if self.blind:
            blind = [LABELS.get(a, a) for a in self.algorithms
                     if references_for(a, self.exact, self.blind) is self.blind]
            if blind:
                notes.append(f"Gaps of the flow-blind planners ({', '.join(blind)}) are to the "
                             f"exact optima without the flow rule (the rule they obey); the "
                             f"flow-aware planners' are to the rule-abiding optima.")
        if self._physics_differs():
            own = [LABELS.get(a, a) for a in self.algorithms
                   if references_for(a, self.exact, self.blind, self.physics) is self.physics]
            if own:
                notes.append(f"Gaps of the planners with the physics rule ({', '.join(own)}) "
                             f"are to the exact optima under the physics rule.")
        return notes

    def to_markdown(self) -> str:
        head = f"Table {self.table_number}" if self.table_number else "Table"
        counts = ", ".join(f"{LABELS.get(a, a)}: {self.ours[a]['trials']} trials"
                           for a in self.algorithms)
        lines = [f"# {head}: {self.title}", "",
                 (f"Paper = the published value; ours = this run ({counts}). Our means are "
                  f"over all of a planner's trials unless the cell says n=k of N; ± is the "
                  f"standard deviation over those trials."), ""]
        beyond = [LABELS.get(a, a) for a in self.algorithms if a in BEYOND_PAPER]
        if beyond:
            lines += [f"{', '.join(beyond)}: beyond the paper (GAM obeying the physics "
                      f"rule, every move flyable, instead of Algorithm 2).", ""]
        header = ["Metric"]
        for alg in self.algorithms:
            header += [f"{LABELS.get(alg, alg)} (paper)", f"{LABELS.get(alg, alg)} (ours)"]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for metric in self.metrics():
            row = [METRIC_LABELS[metric]]
            for alg in self.algorithms:
                paper = self.paper.get(metric, {}).get(PAPER_COLUMN.get(alg, ""), "")
                row += [paper or "–", cell_text(metric, self.ours[alg])]
            lines.append("| " + " | ".join(row) + " |")
        measure = next((r.get("measure") for r in self.measures if r.get("measure")), None)
        notes = [("Average iteration: the paper's row, counted by the GA parameters' "
                  "convergence measure" + (f" (`{measure}`; config/README.md)" if measure else
                                           " (a tour: the order GA's convergence iteration "
                                           "plus the mean of its legs', each leg counted by "
                                           "the GA parameters' `convergence_measure`; "
                                           "config/README.md)") + "; the rows below give "
                  "every measure a record carries. "
                  "Iterations to within 2%: the first iteration (0: the initial population) "
                  "whose best path's E ≤ 1.02·E*, E* the optimum under the rule the planner "
                  "obeys, averaged over the trials that get there; like the gaps, over the "
                  "trials whose path keeps that rule (never: of those).")]
        notes += self._reference_notes()
        if "exact-time" in self.exact:
            notes.append("Travel time ÷ exact fastest's: each flyable trial's travel time over "
                         "the exact fastest " + ("tour's (its own order)" if any(
                             "order" in rec for rec in self.exact.values()) else "path's")
                         + " in the same current.")
        if any("legs" in r for r in self.exact.values()):
            notes.append("A tour's E is the sum of its legs' E; E* is the Held-Karp minimum "
                         "over exact min-E legs.")
        walks = [label for label, rec, _ in self._references() if rec.get("revisited_cells")]
        if walks:
            notes.append(f"{'; '.join(walks)}: the minimum of E over walks revisits cells (a "
                         f"loop turns more gently than one sharp corner), so it is a lower "
                         f"bound for the loop-free paths the GAs keep, and E gaps to it are "
                         f"upper bounds.")
        lines += [""] + [f"- {n}" for n in notes]
        if self.exact or self.unsolved or self.blind:
            lines += ["", "Exact references (beyond the paper):", "",
                      ("| Reference | Path length (m) | E = ω1·D + ω2·S | Inflections | "
                       "Travel time (s) | Order | Paper's rule · flyable |"),
                      "|---|---|---|---|---|---|---|"]
            for label, rec, blind in self._references():
                tt = rec.get("travel_time_s")
                order = rec.get("order")
                tt_text = "–" if tt is None else f"{tt:.2f}"
                order_text = "–" if order is None else _order_label(order)
                lines.append(f"| {label} | {rec['length_m']:.2f} | "
                             f"{rec['fitness']:.3f} | {rec['inflections']} | {tt_text} | "
                             f"{order_text} | "
                             f"{'not judged (no flow rule)' if blind else _verdicts(rec)} |")
            for alg in self.unsolved:
                lines.append(f"| {LABELS.get(alg, alg)} | no feasible path exists | – | – | – "
                             f"| – | – |")
        if self.stats:
            proposed = next(a for a in PROPOSED if a in self.algorithms)
            lines += ["", (f"Statistics over the trials: mean ± 95% interval (t), and the "
                      f"two-sided Mann-Whitney U test of {LABELS[proposed]} against each "
                      f"baseline (p < 0.05: the difference is unlikely to be chance)."), "",
                      ("| Metric | Planner | n | Mean ± 95% | p vs "
                      f"{LABELS[proposed]} |"), "|---|---|---|---|---|"]
            for row in self.stats:
                p = "–" if row["p_vs_proposed"] is None else f"{row['p_vs_proposed']:.3g}"
                lines.append(f"| {row['label']} | {LABELS.get(row['algorithm'])} | {row['n']} | "
                             f"{row['mean']:.2f} ± {row['ci95']:.2f} | {p} |")
        return "\n".join(lines) + "\n"


def _with_fitness(records: dict, weights) -> dict:
    return {alg: {**rec, "fitness": cost_of(rec, weights)} for alg, rec in records.items()}


def scenario_table(settings: dict, runs: list[dict], exact_runs: list[dict],
                   paper_tables: dict, blind_runs: list[dict] | None = None,
                   physics_runs: list[dict] | None = None) -> ScenarioTable:
    """Summarize a scenario's runs into its table. `blind_runs`: the exact references without
    the flow rule (a flow task with flow-blind planners), the optima those planners obey;
    `physics_runs`: those under the physics rule (a task of the paper's rule with planners of
    their own physics rule)."""
    name = settings["name"]
    weights = (settings["weights"]["length"], settings["weights"]["smoothness"])
    unsolved = [r["algorithm"] for r in exact_runs if not r.get("path")]
    exact = _with_fitness({r["algorithm"]: r for r in exact_runs if r.get("path")}, weights)
    blind = _with_fitness({r["algorithm"]: r for r in blind_runs or () if r.get("path")},
                          weights)
    algorithms = list(settings["algorithms"])
    by_algorithm = {alg: [r for r in runs if r["algorithm"] == alg] for alg in algorithms}
    flow = settings.get("vmax") is not None
    physics = _with_fitness({r["algorithm"]: r for r in physics_runs or () if r.get("path")},
                            weights)
    ours = {alg: summarize(by_algorithm[alg], exact, weights, flow, blind, physics)
            for alg in algorithms}
    paper = {metric: row for (scenario, metric), row in paper_tables.items() if scenario == name}
    return ScenarioTable(scenario=name, title=settings.get("title", name),
                         table_number=settings.get("table"), algorithms=algorithms, ours=ours,
                         paper=paper, exact=exact, stats=statistics(by_algorithm),
                         unsolved=unsolved, blind=blind,
                         measures=[r.get("convergence") or {} for r in runs], physics=physics)
