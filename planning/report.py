"""Tables of a scenario's runs beside the paper's (Tables 1-6), with the exact references.

Metrics per planner over its trials (the paper's four rows first):

- optimal path length: the shortest path any trial found (obstacle-free paths; as in the
  paper, a flow-blind path that crosses strong current still counts here, and fails below);
- average path length, average iteration (the convergence iteration: first iteration whose best
  cost equals the run's final best), inflection points (mean);
- success rate: share of trials whose path is obstacle-free and breaks no flow rule;
- infeasible segments (mean per trial), travel time (mean over trials that can be flown);
- length gap: mean (length − exact shortest) / exact shortest, %; fitness gap: mean
  (E − E*) / E*, %, with E = ω1·D + ω2·S recomputed for every planner with the scenario's weights
  and E* from the exact-fitness planner.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planning.registry import LABELS

PAPER_TABLES = Path(__file__).resolve().parent.parent / "config" / "paper_tables.csv"
PAPER_COLUMN = {"ga": "conventional_ga", "improved-ga": "improved_ga", "gam": "gam",
                "ga+ga": "conventional_ga", "ga+improved-ga": "improved_ga",
                "tsp-gam+gam": "gam"}
PAPER_METRICS = ("traversal_order", "optimal_path_length_m", "average_path_length_m",
                 "average_iteration", "inflection_points")
METRIC_LABELS = {
    "traversal_order": "Traversal order",
    "optimal_path_length_m": "Optimal path length (m)",
    "average_path_length_m": "Average path length (m)",
    "average_iteration": "Average iteration",
    "inflection_points": "Inflection points",
    "success_rate": "Success rate (no obstacle, no flow-rule breach)",
    "infeasible_segments": "Infeasible segments (mean)",
    "travel_time_s": "Travel time in the current (s, mean)",
    "length_gap_pct": "Length gap to exact shortest (%, mean)",
    "fitness_gap_pct": "Fitness gap to exact min E (%, mean)",
}
DECIMALS = {"optimal_path_length_m": 2, "average_path_length_m": 2, "average_iteration": 1,
            "inflection_points": 1, "success_rate": 2, "infeasible_segments": 1,
            "travel_time_s": 2, "length_gap_pct": 2, "fitness_gap_pct": 2}


def load_paper_tables(path=PAPER_TABLES) -> dict:
    """{(scenario, metric): {column: value string}} from the paper's tables."""
    out = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            out[(row["scenario"], row["metric"])] = row
    return out


def cost_of(record: dict, weights) -> float:
    """E = ω1·D + ω2·S of a run record, with the scenario's weights (Eq. 5)."""
    return weights[0] * record["length_m"] + weights[1] * record["smoothness"]


def best_runs(runs: list[dict]) -> dict[str, dict]:
    """Per algorithm, the trial to draw: the shortest feasible path, else the shortest path."""
    best = {}
    for r in sorted(runs, key=lambda r: (r["algorithm"], r["trial"])):
        if not r.get("path"):
            continue
        key = (not r["feasible"], r["length_m"], r["trial"])
        if r["algorithm"] not in best or key < best[r["algorithm"]][0]:
            best[r["algorithm"]] = (key, r)
    return {alg: r for alg, (key, r) in best.items()}


def _order_label(order) -> str:
    return "".join(f"P{i + 1}" for i in order)


def summarize(runs: list[dict], exact: dict[str, dict], weights, flow: bool = False) -> dict:
    """The metrics of one planner's trials (`flow`: the task has a current and a vmax, so a
    path without a finite travel time is unreachable)."""
    with_path = [r for r in runs if r.get("path")]
    lengths = np.array([r["length_m"] for r in with_path])
    out = {"trials": len(runs)}
    if "order" in (runs[0] if runs else {}):
        orders = Counter(_order_label(r["order"]) for r in runs)
        out["traversal_order"] = min(orders.items(), key=lambda kv: (-kv[1], kv[0]))[0]
    if with_path:
        out["optimal_path_length_m"] = float(lengths.min())
        out["average_path_length_m"] = float(lengths.mean())
        out["inflection_points"] = float(np.mean([r["inflections"] for r in with_path]))
        out["infeasible_segments"] = float(np.mean([len(r.get("infeasible_segments") or [])
                                                    for r in with_path]))
        times = [r["travel_time_s"] for r in with_path
                 if r.get("travel_time_s") is not None and math.isfinite(r["travel_time_s"])]
        if times:
            out["travel_time_s"] = float(np.mean(times))
        elif flow:
            out["travel_time_s"] = "unreachable"
        if "exact" in exact:
            ref = exact["exact"]["length_m"]
            out["length_gap_pct"] = float(np.mean((lengths - ref) / ref * 100))
        if "exact-fitness" in exact:
            ref = cost_of(exact["exact-fitness"], weights)
            out["fitness_gap_pct"] = float(np.mean(
                [(cost_of(r, weights) - ref) / ref * 100 for r in with_path]))
    iterations = [r["converged_iteration"] for r in runs if r.get("converged_iteration") is not None]
    if iterations:
        out["average_iteration"] = float(np.mean(iterations))
    out["success_rate"] = float(np.mean([bool(r["feasible"]) for r in runs])) if runs else 0.0
    return out


#: With at least this many trials per planner the tables add 95% intervals and rank tests.
STATS_MIN_TRIALS = 30
STATS_METRICS = (("converged_iteration", "Average iteration"),
                 ("inflections", "Inflection points"), ("length_m", "Path length (m)"))
PROPOSED = ("gam", "tsp-gam+gam")


def statistics(runs_by_algorithm: dict[str, list[dict]]) -> list[dict]:
    """Mean ± 95% t-interval per planner and metric, and the two-sided Mann-Whitney U test
    (scipy.stats.mannwhitneyu) of the proposed planner (GAM / TSP-GAM+GAM) against each
    baseline; empty unless every planner has at least STATS_MIN_TRIALS trials."""
    from scipy import stats

    if not runs_by_algorithm or min(len(r) for r in runs_by_algorithm.values()) < STATS_MIN_TRIALS:
        return []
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
    if metric == "success_rate":
        return f"{100 * value:.0f}%"
    return f"{value:.{DECIMALS.get(metric, 2)}f}"


@dataclass
class ScenarioTable:
    """A scenario's table: planner rows beside the paper's, and the exact references."""

    scenario: str
    title: str
    table_number: int | None
    algorithms: list[str]
    ours: dict
    paper: dict
    exact: dict
    stats: list
    unsolved: list

    def metrics(self) -> list[str]:
        """The rows to show: the paper's metrics first, then ours, each if any planner has it."""
        present = {m for summary in self.ours.values() for m in summary}
        return [m for m in METRIC_LABELS if m in present]

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(["scenario", "metric", "algorithm", "paper", "ours"])
        for metric in self.metrics():
            for alg in self.algorithms:
                paper = self.paper.get(metric, {}).get(PAPER_COLUMN.get(alg, ""), "")
                writer.writerow([self.scenario, metric, alg, paper,
                                 format_metric(metric, self.ours[alg].get(metric))])
        for alg, rec in self.exact.items():
            writer.writerow([self.scenario, "exact_length_m", alg, "", f"{rec['length_m']:.2f}"])
            writer.writerow([self.scenario, "exact_fitness", alg, "", f"{rec['fitness']:.4f}"])
            if rec.get("travel_time_s") is not None:
                writer.writerow([self.scenario, "exact_travel_time_s", alg, "",
                                 f"{rec['travel_time_s']:.2f}"])
            if rec.get("order") is not None:
                writer.writerow([self.scenario, "exact_traversal_order", alg, "",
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
        exact = {alg: {k: rec.get(k) for k in ("length_m", "fitness", "inflections",
                                                  "travel_time_s", "order")}
                 for alg, rec in self.exact.items()}
        return {"scenario": self.scenario, "title": self.title, "table": self.table_number,
                "algorithms": self.algorithms, "ours": self.ours, "exact": exact,
                "unsolved": self.unsolved,
                "markdown": self.to_markdown(), "csv": self.to_csv()}

    def to_markdown(self) -> str:
        head = f"Table {self.table_number}" if self.table_number else "Table"
        counts = ", ".join(f"{LABELS.get(a, a)}: {self.ours[a]['trials']} trials"
                           for a in self.algorithms)
        lines = [f"# {head}: {self.title}", "",
                 f"Paper = the published value; ours = this run ({counts}).", ""]
        header = ["Metric"]
        for alg in self.algorithms:
            header += [f"{LABELS.get(alg, alg)} (paper)", f"{LABELS.get(alg, alg)} (ours)"]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for metric in self.metrics():
            row = [METRIC_LABELS[metric]]
            for alg in self.algorithms:
                paper = self.paper.get(metric, {}).get(PAPER_COLUMN.get(alg, ""), "")
                row += [paper or "–", format_metric(metric, self.ours[alg].get(metric))]
            lines.append("| " + " | ".join(row) + " |")
        if self.exact or self.unsolved:
            lines += ["", "Exact references (beyond the paper):", "",
                      ("| Reference | Path length (m) | E = ω1·D + ω2·S | Inflections | "
                       "Travel time (s) | Order |"), "|---|---|---|---|---|---|"]
            for alg, rec in self.exact.items():
                tt = rec.get("travel_time_s")
                order = rec.get("order")
                tt_text = "–" if tt is None else f"{tt:.2f}"
                order_text = "–" if order is None else _order_label(order)
                lines.append(f"| {LABELS.get(alg, alg)} | {rec['length_m']:.2f} | "
                             f"{rec['fitness']:.3f} | {rec['inflections']} | {tt_text} | "
                             f"{order_text} |")
            for alg in self.unsolved:
                lines.append(f"| {LABELS.get(alg, alg)} | no feasible path exists | – | – | – "
                             f"| – |")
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


def scenario_table(settings: dict, runs: list[dict], exact_runs: list[dict],
                   paper_tables: dict) -> ScenarioTable:
    """Summarize a scenario's runs into its table."""
    name = settings["name"]
    weights = (settings["weights"]["length"], settings["weights"]["smoothness"])
    unsolved = [r["algorithm"] for r in exact_runs if not r.get("path")]
    exact = {r["algorithm"]: r for r in exact_runs if r.get("path")}
    if "exact-fitness" in exact:
        exact["exact-fitness"] = {**exact["exact-fitness"],
                                  "fitness": cost_of(exact["exact-fitness"], weights)}
    for alg in ("exact", "exact-time"):
        if alg in exact:
            exact[alg] = {**exact[alg], "fitness": cost_of(exact[alg], weights)}
    algorithms = list(settings["algorithms"])
    by_algorithm = {alg: [r for r in runs if r["algorithm"] == alg] for alg in algorithms}
    flow = settings.get("vmax") is not None
    ours = {alg: summarize(by_algorithm[alg], exact, weights, flow) for alg in algorithms}
    paper = {metric: row for (scenario, metric), row in paper_tables.items() if scenario == name}
    return ScenarioTable(scenario=name, title=settings.get("title", name),
                         table_number=settings.get("table"), algorithms=algorithms, ours=ours,
                         paper=paper, exact=exact, stats=statistics(by_algorithm),
                         unsolved=unsolved)
