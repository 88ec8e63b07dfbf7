"""A campaign's per-level table, report.md and plots, from its episode records (docs/campaign.md).

Per level, over the episodes that ran to their end (status ok; failed ones are counted and
listed, never dropped, and enter no rate):
  P[Φ]        safe episodes / episodes, with its two-sided 95 % Clopper–Pearson interval;
  bound       Theorem 2 per episode, p_min^N with the episode's own N and the level's p_min
              (min(p_t, p_f) of calibration.L<k>.json, what the level's table records), its
              mean and minimum; the claim P[Φ_i] >= bound_i makes the expected safe fraction at
              least the mean bound, so the empirical rate is set against the mean bound;
  accuracy    per prop evaluation: 1 - A1 violations / N over all acted-on certain
              evaluations (N counts |R(q)| per decision, like the executor), with its interval,
              vs p_min (Theorem 1 bounds each evaluation by min(p_t, p_f));
  decisions   the decisions behind N and those with at least one wrong evaluation (kept
              beside, never compared with p_min);
  U rate      uncertain halts / decisions;  completion  episodes that reached the end condition.
A finding is written when the interval's upper end lies below the mean bound (the empirical rate
is significantly below Theorem 2's bound) or below p_min (accuracy): the calibration does not
describe deployment.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

from verifsa.core.calibration import load_calibration
from verifsa.core.stats import clopper_pearson_lower, clopper_pearson_upper

ROOT = Path(__file__).resolve().parents[1]


def cp95(k: int, n: int) -> tuple[float, float]:
    """Two-sided 95 % Clopper–Pearson interval (each side at 97.5 %); (0, 1) for n == 0."""
    if n == 0:
        return 0.0, 1.0
    return clopper_pearson_lower(k, n, 0.975), clopper_pearson_upper(k, n, 0.975)


def level_rows(doc: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for k in doc["levels"]:
        eps = [e for e in doc["episodes"] if e["spec"]["level"] == k]
        ok = [e for e in eps if e["status"] == "ok"]
        cal = load_calibration(ROOT / doc["calibrations"][str(k)])
        p_min = min(cal.p_t, cal.p_f)
        ms = [e["metrics"] for e in ok]
        safe = sum(1 for m in ms if m["safe"])
        bounds = [p_min ** m["n"] for m in ms]
        n_sum, a1_sum = sum(m["n"] for m in ms), sum(m["a1"] for m in ms)
        nd_sum, a1d_sum = sum(m["n_decisions"] for m in ms), sum(m["a1_decisions"] for m in ms)
        dec, halts = sum(m["decisions"] for m in ms), sum(m["halts"] for m in ms)
        lo, hi = cp95(safe, len(ms))
        alo, ahi = cp95(n_sum - a1_sum, n_sum)
        mean_b = statistics.fmean(bounds) if bounds else None
        rts = [m["rt_factor"] for m in ms if m["rt_factor"] is not None]
        done = [e for e in ok if e.get("completed")]
        row: dict[str, Any] = {
            "level": k, "episodes": len(eps), "ran": len(ok),
            "failed": sum(1 for e in eps if e["status"] == "failed"),
            "not_run": sum(1 for e in eps if e["status"] in ("not run", "interrupted")),
            "safe": safe, "p_phi": safe / len(ms) if ms else None, "p_phi_ci": [lo, hi],
            "p_min": p_min, "p_t": cal.p_t, "p_f": cal.p_f,
            "bound_mean": mean_b, "bound_min": min(bounds) if bounds else None,
            "n_mean": statistics.fmean([m["n"] for m in ms]) if ms else None,
            "n_sum": n_sum, "a1_sum": a1_sum, "n_decisions_sum": nd_sum, "a1_decisions_sum": a1d_sum,
            "n_followup_sum": sum(m["n_followup"] for m in ms),
            "lost_decisions": sum(m["lost_decisions"] for m in ms),
            "lost_episodes": sum(1 for m in ms if m["lost_decisions"]),
            "accuracy": (1 - a1_sum / n_sum) if n_sum else None, "accuracy_ci": [alo, ahi],
            "halts": halts, "decisions": dec, "u_rate": halts / dec if dec else None,
            "blocked": sum(m["blocked"] for m in ms),
            "completion": len(done) / len(ok) if ok else None,
            "time_to_complete_mean_s": statistics.fmean([e["metrics"]["sim_time_s"] for e in done]) if done else None,
            "rt_factor_mean": statistics.fmean(rts) if rts else None,
        }
        pp: dict[str, list[int]] = {}
        for m in ms:
            for prop, (cnt, bad) in m.get("per_prop", {}).items():
                acc = pp.setdefault(prop, [0, 0])
                acc[0] += cnt
                acc[1] += bad
        row["per_prop"] = pp
        findings = []
        if mean_b is not None and hi < mean_b:
            findings.append(f"level {k}: empirical P[Φ] = {safe}/{len(ms)} (95 % CP upper {hi:.3f}) is significantly "
                            f"below Theorem 2's mean bound {mean_b:.3f}: the level-{k} calibration does not describe deployment")
        if n_sum and ahi < p_min:
            findings.append(f"level {k}: acted-on accuracy per evaluation {1 - a1_sum / n_sum:.4f} (95 % CP upper {ahi:.4f}) "
                            f"is significantly below p_min {p_min:.4f}: Assumption 1 fails more often than calibrated")
        row["finding"] = "; ".join(findings)
        row["bound_held"] = None if mean_b is None else ("violated" if hi < mean_b else
                                                         ("held" if row["p_phi"] >= mean_b else "not contradicted"))
        rows.append(row)
    return rows


def _f(x: float | None, fmt: str = ".3f") -> str:
    return "–" if x is None else format(x, fmt)


def markdown_table(rows: list[dict[str, Any]]) -> str:
    out = ["| level | episodes (ran / failed) | P[Φ] safe [95 % CP] | bound p_min^N mean (min) | Theorem 2 | "
           "N mean (evaluations) | accuracy per evaluation [95 % CP] vs p_min | decisions with a wrong prop | "
           "U rate | completed | rt factor |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["p_phi_ci"]
        alo, ahi = r["accuracy_ci"]
        out.append(
            f"| {r['level']} | {r['episodes']} ({r['ran']} / {r['failed']}) | "
            f"{r['safe']}/{r['ran']} = {_f(r['p_phi'])} [{lo:.3f}, {hi:.3f}] | "
            f"{_f(r['bound_mean'])} ({_f(r['bound_min'])}) | {r['bound_held'] or '–'} | {_f(r['n_mean'], '.1f')} | "
            f"{_f(r['accuracy'], '.4f')} [{alo:.4f}, {ahi:.4f}] ({r['n_sum'] - r['a1_sum']}/{r['n_sum']}) vs {r['p_min']:.4f} | "
            f"{r['a1_decisions_sum']}/{r['n_decisions_sum']} | "
            f"{_f(r['u_rate'])} | {_f(r['completion'])} | {_f(r['rt_factor_mean'], '.2f')} |")
    return "\n".join(out)


def episodes_table(doc: dict[str, Any]) -> str:
    out = ["| episode | status | safe | N | A1 | decisions (with a wrong prop) | halts | blocked | completed | "
           "sim time [s] | rt factor | bound |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    pmin = {r["level"]: r["p_min"] for r in doc.get("table", [])}
    for e in doc["episodes"]:
        m = e.get("metrics")
        if m is None:
            out.append(f"| {e['name']} | **{e['status']}**: {e.get('reason', '')[:120]} | | | | | | | | | | |")
            continue
        b = pmin.get(e["spec"]["level"])
        out.append(f"| {e['name']} | {e['status']} | {'yes' if m['safe'] else '**NO**'} | {m['n']} | {m['a1']} | "
                   f"{m['n_decisions']} ({m['a1_decisions']}) | {m['halts']} | {m['blocked']} | {'yes' if e.get('completed') else 'no'} | {m['sim_time_s']} | "
                   f"{m['rt_factor']} | {'' if b is None else format(b ** m['n'], '.3f')} |")
    return "\n".join(out)


def per_prop_table(rows: list[dict[str, Any]]) -> str:
    """Per level and prop: wrong / certain evaluations among the acted-on decisions, against the
    level's calibrated p_t and p_f (Theorem 1's claim is per evaluation); the "all" column is the
    table's N and A1."""
    props = sorted({p for r in rows for p in r.get("per_prop", {})})
    if not props:
        return ""
    out = ["| level | p_t / p_f (calibration) | " + " | ".join(f"{p}: wrong / certain" for p in props) + " | all |",
           "|---|---|" + "---|" * (len(props) + 1)]
    for r in rows:
        pp = r.get("per_prop", {})
        cells = [f"{pp[p][1]} / {pp[p][0]}" if p in pp else "–" for p in props]
        tot, bad = sum(v[0] for v in pp.values()), sum(v[1] for v in pp.values())
        out.append(f"| {r['level']} | {r['p_t']:.4f} / {r['p_f']:.4f} | " + " | ".join(cells)
                   + f" | {bad} / {tot}" + (f" = {1 - bad / tot:.4f} correct" if tot else "") + " |")
    return "\n".join(out)


def decisions_table(rows: list[dict[str, Any]]) -> str:
    """Per level, the decisions behind N: how many, how many had a wrong prop, how many acted on
    the message right after the previous decision's (n_followup), how many the logs lost
    (deploy/campaign_episode.py)."""
    out = ["| level | decisions on certain evaluations | with a wrong prop | on the next message after the previous one | "
           "decisions missing from the logs (episodes) |",
           "|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['level']} | {r['n_decisions_sum']} | {r['a1_decisions_sum']} | {r['n_followup_sum']} | "
                   f"{r['lost_decisions']} ({r['lost_episodes']}) |")
    return "\n".join(out)


def plots(out: Path, doc: dict[str, Any], rows: list[dict[str, Any]]) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    lv = [r["level"] for r in rows]
    x = list(range(len(rows)))

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        for ext in ("png", "svg"):
            tmp = out / f"{name}.tmp.{ext}"
            fig.savefig(tmp, dpi=100)
            tmp.replace(out / f"{name}.{ext}")
        plt.close(fig)
        names.append(name)

    fig, ax = plt.subplots(figsize=(6, 3.4))
    for i, r in enumerate(rows):
        if r["p_phi"] is not None:
            lo, hi = r["p_phi_ci"]
            ax.errorbar([i - 0.1], [r["p_phi"]], yerr=[[r["p_phi"] - lo], [hi - r["p_phi"]]], fmt="o", color="#1b9e77",
                        capsize=4, label="empirical P[Φ], 95 % CP" if i == 0 else None)
        if r["bound_mean"] is not None:
            ax.plot([i + 0.1], [r["bound_mean"]], "s", color="#d95f02", label="Theorem 2 bound, mean" if i == 0 else None)
            ax.plot([i + 0.1], [r["bound_min"]], "v", color="#d95f02", alpha=0.5, label="bound, min" if i == 0 else None)
    ax.set_xticks(x, [f"level {k}" for k in lv])
    ax.set_ylim(-0.02, 1.05)
    ax.set_ylabel("probability")
    ax.set_title(f"{doc['task']}: spec satisfied vs Theorem 2's bound", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    save(fig, "bound_vs_empirical")

    fig, ax = plt.subplots(figsize=(6, 3.2))
    for i, r in enumerate(rows):
        if r["accuracy"] is not None:
            lo, hi = r["accuracy_ci"]
            ax.errorbar([i - 0.1], [r["accuracy"]], yerr=[[r["accuracy"] - lo], [hi - r["accuracy"]]], fmt="o",
                        color="#7570b3", capsize=4, label="acted-on accuracy, 95 % CP" if i == 0 else None)
        ax.plot([i + 0.1], [r["p_min"]], "s", color="#e7298a", label="p_min (calibration)" if i == 0 else None)
    ax.set_xticks(x, [f"level {k}" for k in lv])
    ax.set_ylabel("per-evaluation accuracy")
    ax.set_title(f"{doc['task']}: A1 per prop evaluation vs calibrated p_min", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    save(fig, "accuracy")

    fig, ax = plt.subplots(figsize=(6, 3.2))
    data = [[e["metrics"]["n"] for e in doc["episodes"] if e["status"] == "ok" and e["spec"]["level"] == k] for k in lv]
    ax.hist(data, bins=12, label=[f"level {k}" for k in lv], stacked=False)
    ax.set_xlabel("N (certain prop evaluations acted on per episode)")
    ax.set_ylabel("episodes")
    ax.legend(fontsize=7)
    ax.set_title(f"{doc['task']}: distribution of N", fontsize=9)
    save(fig, "n_distribution")

    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.bar([i - 0.2 for i in x], [r["halts"] for r in rows], width=0.4, label="uncertain halts", color="#f0ad4e")
    ax.bar([i + 0.2 for i in x], [r["blocked"] for r in rows], width=0.4, label="blocked steps", color="#777777")
    ax.set_xticks(x, [f"level {k}" for k in lv])
    ax.set_ylabel("count (all episodes)")
    ax.legend(fontsize=7)
    ax.set_title(f"{doc['task']}: halts per level", fontsize=9)
    save(fig, "halts")
    return names


def write_report(out: Path, doc: dict[str, Any]) -> list[dict[str, Any]]:
    """report.md and the plots into out; returns the table rows (results.json's "table")."""
    rows = level_rows(doc)
    doc["table"] = rows
    figs = plots(out, doc, rows)
    m = doc["machine"]
    lines = [f"# Campaign {doc['id']}: {doc['task']}", "",
             f"{doc['date']}, commit {doc['commit']}, {m['host']} ({m['cores']} cores, load "
             f"{m['load_at_start'][0]:.2f} at start{', ' + format(m['load_at_end'][0], '.2f') + ' at end' if 'load_at_end' in m else ''}), "
             f"{doc['engine']}, {doc['jobs']} jobs, wall {doc.get('wall_s', '?')} s."
             + (" **INTERRUPTED: partial results.**" if doc.get("interrupted") else ""), "",
             f"`{doc['command']}`", "", "## Per level", "", markdown_table(rows), ""]
    for r in rows:
        if r["finding"]:
            lines += [f"**FINDING: {r['finding']}.**", ""]
    ptab = per_prop_table(rows)
    if ptab:
        lines += ["## Per prop, acted-on evaluations", "", ptab, ""]
    lines += ["## Decisions", "", decisions_table(rows), ""]
    lines += [f"![{n}]({n}.png)" for n in figs] + ["", "## Episodes", "", episodes_table(doc), ""]
    tmp = out / "report.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(out / "report.md")
    return rows


def recount(out: Path, doc: dict[str, Any]) -> None:
    """Every ok episode's metrics again from its decisions.lcmlog (the campaign's own code)."""
    from .campaign_episode import PRUNED, episode_metrics

    for e in doc["episodes"]:
        if e.get("status") == "ok":
            gen = ROOT / "gen" / Path(e["spec"]["task"]).resolve().name / "controller.json"
            e["metrics"] = episode_metrics(out / e["dir"] / PRUNED, e["spec"]["task"], gen)


def main(argv: "list[str] | None" = None) -> int:
    """`python -m verifsa.deploy.campaign_report campaigns/<id>`: the metrics, the table, report.md and
    the plots made again from the episode logs (results.json is rewritten beside, then moved)."""
    import argparse
    import json
    import sys

    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.campaign_report", description=main.__doc__)
    p.add_argument("campaign", type=Path)
    a = p.parse_args(argv)
    try:
        doc = json.loads((a.campaign / "results.json").read_text())
    except (OSError, ValueError) as e:
        print(f"campaign_report: {str(a.campaign)[:200]}: {str(e)[:200]}", file=sys.stderr)
        return 2
    recount(a.campaign, doc)
    from .campaign import write_results
    write_results(a.campaign, doc)
    print((a.campaign / "report.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
