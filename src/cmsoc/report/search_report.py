"""Placement-search reports: ranking.csv, report.md, a self-contained report.html,
pareto.png (log–log λ vs κ, the front highlighted, the top sets labelled) and,
for an ss_beam, λ and κ against x/L (Figure 3-3).  All files are written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .files import atomic_write_text  # noqa: E402
from .plots import subplots  # noqa: E402


def ranking_table(result) -> pd.DataFrame:
    rows = []
    for g in result.groups:
        c = result.candidates[g.n_modes]

        def add(kind, r, name=""):
            ctl = r.control
            solved = ctl is not None and ctl.law is not None
            rows.append({
                "n_modes": g.n_modes, "n_actuators": g.n_actuators, "kind": kind, "rank": r.rank, "case": name,
                "actuators": " ".join(r.actuators),
                "equivalent": "; ".join(f"{a} ≡ {', '.join(c.aliases[a])}" for a in r.actuators if a in c.aliases),
                "lambda": r.lam, "kappa": r.kappa, "score": r.score,
                "t_ef": ctl.t_ef if solved else None,
                "slowest_mode": max(ctl.poles, key=lambda p: p.settling_time).mode if solved else None,
                "peak_force": float(np.max(ctl.peak_forces)) if solved else None,
                "cost": ctl.cost if solved else None,
            })
        for r in g.top:
            add("top", r)
        for r in g.pareto:
            add("pareto", r)
        for name, r in g.reference:
            add("case", r, name)
    table = pd.DataFrame(rows)
    for col in ("rank", "slowest_mode"):
        if col in table:
            table[col] = table[col].astype("Int64")          # integers, blank where undefined
    return table


def pareto_figure(g, top_labels: int = 5):
    """|ln λ| against κ (log axis) with the Pareto front and the top sets, each named in the legend.

    A fully actuated group (n_m = n_a) has no λ: its sets are shown as κ by rank instead.  Only finite,
    positive values are drawn (degenerate sets have none)."""
    fig, ax = subplots(figsize=(7, 5))
    full = g.n_modes == g.n_actuators
    drawn = False
    if g.sample is not None and len(g.sample.sets):
        kap = np.asarray(g.sample.kappa, float)
        ok = np.isfinite(kap) & (kap > 0) & ~np.asarray(g.sample.degenerate)
        if full:
            kap = np.sort(kap[ok])
            ax.scatter(np.arange(1, len(kap) + 1), kap, s=4, c="0.7",
                       label=f"sets by κ ({len(kap):,} of {g.n_evaluated:,} shown)")
        else:
            lam = np.asarray(g.sample.lam, float)
            ok &= np.isfinite(lam) & (lam > 0)
            ax.scatter(np.abs(np.log(lam[ok])), kap[ok], s=4, c="0.7",
                       label=f"sets ({int(ok.sum()):,} of {g.n_evaluated:,} shown)")
        drawn = bool(ok.any())
    if not full:
        front = sorted((r for r in g.pareto if r.lam and r.kappa), key=lambda r: abs(np.log(r.lam)))
        if front:
            ax.plot([abs(np.log(r.lam)) for r in front], [r.kappa for r in front], "o-", c="C3", ms=4,
                    label="Pareto front" + ("" if g.front_exact else " (of the sets evaluated)"))
            drawn = True
    for k, r in enumerate(g.top[:top_labels]):
        if r.kappa:
            x = k + 1 if full else (abs(np.log(r.lam)) if r.lam else 0.0)
            ax.plot(x, r.kappa, "s", ms=6, c=f"C{k % 10}", label=f"top {r.rank}: {' '.join(r.actuators)}")
            drawn = True
    if drawn:
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "every set is degenerate", ha="center", transform=ax.transAxes)
    ax.set_xlabel("rank by κ (fully actuated: λ undefined)" if full else "|ln λ|  (0: ideal rate parameter λ = 1)")
    ax.set_ylabel("effort parameter κ (log scale; small is good)")
    ax.set_title(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: " + ("κ by rank" if full else "|ln λ| vs κ"))
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def beam_figure(result, g):
    """λ and κ against x/L (Figure 3-3) for one-actuator ss_beam searches."""
    c = result.candidates[g.n_modes]
    x = c.positions / c.positions.max() * (len(c.positions) / (len(c.positions) + 1))
    from ..placement.scoring import Scorer
    s = Scorer(c.participation, 1)(np.arange(len(c))[:, None])
    fig, ax = subplots(figsize=(7, 4.5))
    ax.plot(x, s.lam, label="λ")
    ax.plot(x, s.kappa, label="κ (mass-normalised modes)")
    ax.axhline(1.0, c="k", lw=0.6, ls=":")
    for v in (1 / 3, 2 / 3):
        ax.axvline(v, c="0.6", lw=0.6, ls="--")
    ax.set_ylim(0, 5)
    ax.set_xlabel("x / L")
    ax.set_title("Rate and effort parameters along the beam (cf. Figure 3-3)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def write_search_report(result, out: Path) -> list[Path]:
    """ranking.csv, report.md, report.html and the figures (pareto.png, ...) in ``out``."""
    from .document import Document

    out = Path(out)
    table = ranking_table(result)
    doc = Document(f"Placement search: {result.title or 'untitled'}")
    doc.text(f"{result.n_candidates} candidates ({result.candidates_kind}), {result.n_evaluated:,} sets evaluated. "
             "Ranking score s = |ln λ| + ln κ (small is good; the order does not depend on force units).")
    if result.skipped:
        doc.text(f"Groups not formed (n_a > n_m): {'; '.join(result.skipped)}.")
    for g in result.groups:
        lines = _group_summary(g)
        doc.heading(lines[0][3:])
        for line in lines[2:]:
            doc.text(line[2:])
    doc.heading("Ranking")
    doc.table(list(table.columns), [[None if _missing(v) else v for v in row] for row in table.itertuples(index=False)])
    for g in result.groups:
        doc.figure("pareto" if len(result.groups) == 1 else f"pareto_{g.key}", pareto_figure(g),
                   f"λ vs κ, n_m = {g.n_modes}, n_a = {g.n_actuators}")
        if result.candidates_kind == "positions" and g.n_actuators == 1:
            doc.figure("beam_lambda_kappa" if len(result.groups) == 1 else f"beam_{g.key}", beam_figure(result, g),
                       "λ and κ against x/L (cf. Figure 3-3)")
    written = [atomic_write_text(out / "ranking.csv", table.to_csv(index=False))]
    return written + doc.write(out)


def _missing(v) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False


def _fmt(v, spec=".4g"):
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _group_summary(g) -> list[str]:
    claim = {"exhaustive": "every set scored: the best set is the best there is",
             "proven_optimal": "branch and bound closed: the best set is proven the best there is",
             "time_limit": f"branch and bound stopped at the time limit: the best set is within {_fmt(g.gap, '.2%')} "
                           "of the proven bound",
             "heuristic": "local search: no claim on how far the best set found is from the best there is"}[g.status]
    objective = "κ" if g.objective == "kappa" else "score |ln λ| + ln κ"
    lines = [f"## n_m = {g.n_modes}, n_a = {g.n_actuators}", "",
             f"- status: **{g.status}** — {claim} (objective: {objective}; {g.seconds:.1f} s)",
             f"- best set: {' '.join(g.best.actuators) if g.best else '–'} (λ {_fmt(g.best.lam if g.best else None)}, "
             f"κ {_fmt(g.best.kappa if g.best else None)}, score {_fmt(g.best.score if g.best else None)}); "
             f"proven bound of the objective {_fmt(g.objective_bound)}",
             f"- sets: {g.n_sets:,} possible, {g.n_evaluated:,} scored, {g.n_pruned:,} excluded by bounds ({g.method}); "
             f"{g.n_degenerate:,} degenerate (dependent actuators, a mode not seen, λ or κ undefined)",
             f"- κ lower bound of the convex relaxation (cvxpy/Clarabel): {_fmt(g.bound.kappa_bound)} ({g.bound.status}); "
             f"best κ found {_fmt(g.best_kappa.kappa if g.best_kappa else None)} "
             f"({' '.join(g.best_kappa.actuators) if g.best_kappa else '–'})",
             "- Pareto front: " + ("exact (every set scored)" if g.front_exact else
                                   "approximate (the front of the sets evaluated)")]
    lines += [f"- {n}" for n in g.notes]
    if g.infeasible:
        lines.append("- over the force limit: " + "; ".join(
            f"{' '.join(r.actuators)} (peak {max(r.control.peak_forces):.4g} N)" for r in g.infeasible))
    if g.rank_correlation:
        lines.append("- Spearman rank correlation over the top sets: " +
                     ", ".join(f"{k.replace('_', ' ')} {_fmt(v, '.2f')}" for k, v in g.rank_correlation.items()) + ".")
    if g.degenerate_examples:
        lines.append("- degenerate examples: " + "; ".join(" ".join(s) for s in g.degenerate_examples[:5]) + ".")
    return lines
