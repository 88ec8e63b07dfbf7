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
Beside them, the tests that can fail (core/boundtest.py; what each assumes is said there):
  Theorem 2 test  the exact one-sided binomial test of the safe count against the bound fixed
              before the campaign, p^budget (budget: task.yaml's n_max; p the rate the executor's
              running bound and make gen's Budget line use, the worst min(p_t, p_f) of the props
              the controller reads at the level's calibration: results.json's bound_rates), with its p-value, Holm-adjusted over the campaign's levels, the count at
              or below which it refutes, and the true P[Φ] it would catch at 80 % power;
              "not testable at this size" where even all episodes unsafe would not refute it;
  E           clean episodes: no acted-on critical evaluation wrong or unjudged (make gen's
              proved critical set); by the proof P[Φ] >= P[E], whatever the correlation inside
              an episode; its one-sided 95 % Clopper–Pearson lower bound, and the same exact
              test against p_min^budget (the budget counts critical evaluations);
  over budget the episodes whose N_crit exceeded the budget (the printed bound does not cover them);
  accuracy [bootstrap]  per evaluation with a 95 % cluster bootstrap over episodes (evaluations
              inside one episode share its lighting draw: they are not independent draws), over
              the judged evaluations only (n_unjudged: props or truth missing, shown, never
              counted as correct), per prop and per predicted value against the calibration's
              one-sided lower bounds p_t_lower / p_f_lower.
A finding is written when a test refutes the bound, or when the bootstrap interval's upper end
lies below the calibration's lower bound (accuracy per level, per prop and value): the calibration
does not describe deployment.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any, Sequence

from verifsa.core import boundtest
from verifsa.core.calibration import Calibration, load_calibration
from verifsa.core.stats import Counts, clopper_pearson_lower, clopper_pearson_upper

ROOT = Path(__file__).resolve().parents[1]


def cp95(k: int, n: int) -> tuple[float, float]:
    """Two-sided 95 % Clopper–Pearson interval (each side at 97.5 %); (0, 1) for n == 0."""
    if n == 0:
        return 0.0, 1.0
    return clopper_pearson_lower(k, n, 0.975), clopper_pearson_upper(k, n, 0.975)


def _judged(m: dict[str, Any]) -> int:
    """The episode's evaluations with props and truth in the log (older records: all of N)."""
    return int(m["n"] - m.get("n_unjudged", 0))


def _acc(pairs: "Sequence[tuple[int, int]]") -> float | None:
    """1 - wrong / certain over (wrong, certain) pairs; None without a certain evaluation."""
    n = sum(p[1] for p in pairs)
    return 1.0 - sum(p[0] for p in pairs) / n if n else None


def _lower(cal: Calibration, prop: str | None, value: str) -> float:
    """The calibration's one-sided lower bound on p_t ("T") or p_f ("F"), the prop's own where
    the file has per-prop counts, else the pooled one."""
    c: Counts = cal.per_prop.get(prop, cal.total) if prop is not None else cal.total
    lt, lf = c.lower(cal.confidence)
    return lt if value == "T" else lf


def accuracy_rows(ms: list[dict[str, Any]], cal: Calibration) -> list[dict[str, Any]]:
    """Per prop and predicted value: wrong / certain over the level's episodes, the accuracy with
    its cluster bootstrap (episodes the unit), and the calibration's lower bound for it."""
    out = []
    props = sorted({p for m in ms for p in m.get("per_value", {})})
    for prop in props:
        for v in ("T", "F"):
            pairs = [(m["per_value"][prop][v][1], m["per_value"][prop][v][0]) for m in ms
                     if prop in m.get("per_value", {})]
            cnt = sum(p[1] for p in pairs)
            if not cnt:
                continue
            bad = sum(p[0] for p in pairs)
            lo, hi = boundtest.cluster_bootstrap(pairs, _acc)
            out.append({"prop": prop, "value": v, "certain": cnt, "wrong": bad, "accuracy": 1 - bad / cnt,
                        "bootstrap": [lo, hi], "calib_lower": _lower(cal, prop, v)})
    return out


def level_rows(doc: dict[str, Any]) -> list[dict[str, Any]]:
    budget = doc.get("budget")
    rows = []
    for k in doc["levels"]:
        eps = [e for e in doc["episodes"] if e["spec"]["level"] == k]
        ok = [e for e in eps if e["status"] == "ok"]
        cal = load_calibration(ROOT / doc["calibrations"][str(k)])
        p_min = min(cal.p_t, cal.p_f)
        rate = float(doc.get("bound_rates", {}).get(str(k), p_min))   # the executor's rate (campaign.py)
        ms = [e["metrics"] for e in ok]
        safe = sum(1 for m in ms if m["safe"])
        bounds = [p_min ** m["n"] for m in ms]
        n_sum, a1_sum = sum(m["n"] for m in ms), sum(m["a1"] for m in ms)
        nd_sum, a1d_sum = sum(m["n_decisions"] for m in ms), sum(m["a1_decisions"] for m in ms)
        dec, halts = sum(m["decisions"] for m in ms), sum(m["halts"] for m in ms)
        lo, hi = cp95(safe, len(ms))
        judged = sum(_judged(m) for m in ms)
        alo, ahi = cp95(judged - a1_sum, judged)
        blo, bhi = boundtest.cluster_bootstrap([(m["a1"], _judged(m)) for m in ms], _acc)
        p_lower = min(_lower(cal, None, "T"), _lower(cal, None, "F"))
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
            "n_unjudged_sum": n_sum - judged,
            "accuracy": (1 - a1_sum / judged) if judged else None, "accuracy_ci": [alo, ahi],
            "accuracy_bootstrap": [blo, bhi], "p_min_lower": p_lower,
            "accuracy_per_value": accuracy_rows(ms, cal),
            "budget": budget, "p_eval": rate, "bound_fixed": None if budget is None else rate ** budget,
            "over_budget": None if budget is None else sum(1 for m in ms if m.get("n_crit", m["n"]) > budget),
            "clean": sum(1 for m in ms if m.get("clean")) if all("clean" in m for m in ms) else None,
            # episodes that acted on no wrong critical value, unjudged ones counted as right: the E
            # test refutes on this count, so a refutation holds whatever the unjudged values were
            "clean_if_judged": (sum(1 for m in ms if m.get("a1_crit", 0) == 0)
                                if all("clean" in m for m in ms) else None),
            "n_crit_sum": sum(m.get("n_crit", 0) for m in ms), "a1_crit_sum": sum(m.get("a1_crit", 0) for m in ms),
            "crit_unjudged_sum": sum(m.get("crit_unjudged", 0) for m in ms),
            "halts": halts, "decisions": dec, "u_rate": halts / dec if dec else None,
            "blocked": sum(m["blocked"] for m in ms),
            "completion": len(done) / len(ok) if ok else None,
            "time_to_complete_mean_s": statistics.fmean([e["metrics"]["sim_time_s"] for e in done]) if done else None,
            "rt_factor_mean": statistics.fmean(rts) if rts else None,
            **drift_cells(ms),
        }
        pp: dict[str, list[int]] = {}
        for m in ms:
            for prop, (cnt, bad) in m.get("per_prop", {}).items():
                acc = pp.setdefault(prop, [0, 0])
                acc[0] += cnt
                acc[1] += bad
        row["per_prop"] = pp
        findings = []
        if judged and bhi < p_lower:
            findings.append(f"level {k}: acted-on accuracy per evaluation {1 - a1_sum / judged:.4f} (95 % cluster "
                            f"bootstrap upper {bhi:.4f}) is below the calibration's lower bound {p_lower:.4f}: "
                            f"Assumption 1 fails more often than calibrated")
        for a in row["accuracy_per_value"]:
            if a["bootstrap"][1] < a["calib_lower"]:
                findings.append(f"level {k}: {a['prop']} predicted {a['value']}: accuracy {a['accuracy']:.4f} "
                                f"(bootstrap upper {a['bootstrap'][1]:.4f}) below the calibration's lower bound "
                                f"{a['calib_lower']:.4f}")
        row["clean_lower"] = (clopper_pearson_lower(row["clean"], len(ms), 0.95)
                              if row["clean"] is not None and ms else None)
        row["findings"] = findings
        rows.append(row)
    _theorem2_tests(rows)
    for row in rows:
        for key, what in (("e_test", "clean episodes"), ("theorem2_test", "P[Φ]")):
            t = row[key]
            if t is not None and t["word"] == "refuted":
                row["findings"].insert(0, f"level {row['level']}: {what}: {t['text']}: the level-{row['level']} "
                                          f"calibration does not describe deployment")
        row["finding"] = "; ".join(row.pop("findings"))
    return rows


def _theorem2_tests(rows: list[dict[str, Any]]) -> None:
    """Each level's safe count, and its clean-episode count E, against its fixed bound
    p_min^budget; Holm over every test of the campaign (two a level where E is known). E is
    tested with its unjudged critical values counted as right (clean_if_judged): an episode that
    is unclean only for want of a judgment never carries a refutation."""
    tests: list[tuple[dict[str, Any], str, int]] = []
    for r in rows:
        r["theorem2_test"] = r["e_test"] = None
        if r["bound_fixed"] is not None and r["ran"]:
            tests.append((r, "theorem2_test", r["safe"]))
            if r["clean_if_judged"] is not None:
                tests.append((r, "e_test", r["clean_if_judged"]))
    verdicts = boundtest.judge_bounds([(f"level {r['level']}", k, r["ran"], r["bound_fixed"]) for r, _, k in tests])
    for (r, key, _), v in zip(tests, verdicts):
        r[key] = {"word": v.word, "p_value": v.p_value, "p_adjusted": v.p_adjusted,
                  "k_crit": v.k_crit, "p80": v.p80, "min_refutable": boundtest.min_refutable(v.n, v.alpha),
                  "text": v.text()}


def _f(x: float | None, fmt: str = ".3f") -> str:
    return "–" if x is None else format(x, fmt)


def _test_cell(t: dict[str, Any] | None) -> str:
    if t is None:
        return "–"
    if t["word"] == "not testable at this size":
        return f"not testable at this size (refutes only bounds ≥ {_f(t.get('min_refutable'))})"
    return (f"**{t['word']}** (p = {t['p_adjusted']:.3g} Holm; refuted iff safe ≤ {t['k_crit']}; "
            f"80 % power at P[Φ] ≤ {_f(t['p80'])})")


def _clean_cell(r: dict[str, Any]) -> str:
    """E/ran [its 95 % lower bound], and the count the E test used where unjudged values differ."""
    if r["clean"] is None:
        return "–"
    cell = f"{r['clean']}/{r['ran']} [{_f(r['clean_lower'])}]"
    if r.get("clean_if_judged") not in (None, r["clean"]):
        cell += f" ({r['clean_if_judged']} with the unjudged counted right: the E test's count)"
    return cell


def markdown_table(rows: list[dict[str, Any]]) -> str:
    out = ["| level | episodes (ran / failed) | P[Φ] safe [95 % CP] | bound p_min^budget (budget) | Theorem 2 test | "
           "clean episodes E [95 % lower] | E test | N_crit > budget | bound p_min^N mean (min) | N mean (evaluations) | "
           "accuracy per evaluation [95 % bootstrap] vs calibration's lower bound | unjudged | "
           "decisions with a wrong prop | U rate | completed | rt factor |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["p_phi_ci"]
        blo, bhi = r["accuracy_bootstrap"]
        judged = r["n_sum"] - r["n_unjudged_sum"]
        out.append(
            f"| {r['level']} | {r['episodes']} ({r['ran']} / {r['failed']}) | "
            f"{r['safe']}/{r['ran']} = {_f(r['p_phi'])} [{lo:.3f}, {hi:.3f}] | "
            f"{_f(r['bound_fixed'], '.4f')} ({r['budget'] if r['budget'] is not None else '–'}) | "
            f"{_test_cell(r['theorem2_test'])} | "
            f"{_clean_cell(r)} | "
            f"{_test_cell(r['e_test'])} | {'–' if r['over_budget'] is None else r['over_budget']}/{r['ran']} | "
            f"{_f(r['bound_mean'])} ({_f(r['bound_min'])}) | {_f(r['n_mean'], '.1f')} | "
            f"{_f(r['accuracy'], '.4f')} [{_f(blo, '.4f')}, {_f(bhi, '.4f')}] ({judged - r['a1_sum']}/{judged}) "
            f"vs {r['p_min_lower']:.4f} | {r['n_unjudged_sum']} | "
            f"{r['a1_decisions_sum']}/{r['n_decisions_sum']} | "
            f"{_f(r['u_rate'])} | {_f(r['completion'])} | {_f(r['rt_factor_mean'], '.2f')} |")
    return "\n".join(out)


def per_value_table(rows: list[dict[str, Any]]) -> str:
    """Per level, prop and predicted value: the acted-on accuracy with its cluster bootstrap
    against the calibration's one-sided lower bound for that value (p_t_lower for T, p_f_lower
    for F; the prop's own where the calibration has per-prop counts)."""
    out = ["| level | prop | predicted | wrong / certain | accuracy [95 % bootstrap] | calibration lower bound |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        for a in r["accuracy_per_value"]:
            lo, hi = a["bootstrap"]
            flag = " **below**" if hi < a["calib_lower"] else ""
            out.append(f"| {r['level']} | {a['prop']} | {a['value']} | {a['wrong']} / {a['certain']} | "
                       f"{a['accuracy']:.4f} [{lo:.4f}, {hi:.4f}]{flag} | {a['calib_lower']:.4f} |")
    return "\n".join(out) if len(out) > 2 else ""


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


def drift_cells(ms: list[dict[str, Any]]) -> dict[str, Any]:
    """The drift monitor's columns of a level (episodes from before it have none: None): episodes
    in which it fired (at level 0 these are false alarms, to set against the stated alpha), with
    their CP95 interval, the median decision it fired at, the signals (signal:prop -> episodes),
    and the wrong acted-on evaluations before it fired, of all wrong ones."""
    ds = [m for m in ms if "drift_fired" in m]
    if not ds:
        return {"drift_episodes": 0}
    fired = [m for m in ds if m["drift_fired"]]
    at = sorted(m["drift_at_decision"] for m in fired)
    sig: dict[str, int] = {}
    for m in fired:
        k = f"{m['drift_signal']}:{m['drift_prop']}"
        sig[k] = sig.get(k, 0) + 1
    return {"drift_episodes": len(ds), "drift_fired": len(fired), "drift_rate_ci": list(cp95(len(fired), len(ds))),
            "drift_at_median": at[len(at) // 2] if at else None, "drift_signals": sig,
            "a1_before_drift_sum": sum(m["a1_before_drift"] for m in ds), "a1_drift_eps_sum": sum(m["a1"] for m in ds),
            "contradictions_sum": sum(m["contradictions"] or 0 for m in ds),
            "effect_checks_sum": sum(m["effect_checks"] or 0 for m in ds)}


def drift_table(rows: list[dict[str, Any]]) -> str:
    """Per level, the drift monitor: false alarms at level 0, detection at the others (drift_cells)."""
    out = ["| level | episodes it fired in (CP95) | median decision at firing | signal:prop (episodes) | "
           "wrong acted-on evaluations before firing (of all) | effect contradictions (checks) |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        if not r.get("drift_episodes"):
            continue
        lo, hi = r["drift_rate_ci"]
        sig = ", ".join(f"{k} ({v})" for k, v in sorted(r["drift_signals"].items())) or "-"
        out.append(f"| {r['level']} | {r['drift_fired']} of {r['drift_episodes']} ({lo:.3f}, {hi:.3f}) | "
                   f"{r['drift_at_median'] if r['drift_at_median'] is not None else '-'} | {sig} | "
                   f"{r['a1_before_drift_sum']} ({r['a1_drift_eps_sum']}) | {r['contradictions_sum']} "
                   f"({r['effect_checks_sum']}) |")
    return "\n".join(out) if len(out) > 2 else ""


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
        if r["bound_fixed"] is not None:
            ax.plot([i + 0.1], [r["bound_fixed"]], "D", color="#d95f02", label="Theorem 2 bound at the budget" if i == 0 else None)
        if r["bound_mean"] is not None:
            ax.plot([i + 0.1], [r["bound_mean"]], "s", color="#d95f02", alpha=0.6, label="p_min^N, mean" if i == 0 else None)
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
            lo, hi = r["accuracy_bootstrap"]
            ax.errorbar([i - 0.1], [r["accuracy"]], yerr=[[max(0.0, r["accuracy"] - lo)], [max(0.0, hi - r["accuracy"])]],
                        fmt="o", color="#7570b3", capsize=4,
                        label="acted-on accuracy, 95 % cluster bootstrap" if i == 0 else None)
        ax.plot([i + 0.1], [r["p_min"]], "s", color="#e7298a", label="p_min (calibration)" if i == 0 else None)
        ax.plot([i + 0.1], [r["p_min_lower"]], "v", color="#e7298a", alpha=0.5,
                label="calibration's lower bound" if i == 0 else None)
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
    for k, t in sorted(doc.get("sprt", {}).items()):
        lines += [f"Sequential test (`--stop sprt`), level {k}: H0 P[Φ] = {t['p0']:.4f} against H1 P[Φ] = "
                  f"{t['p1']:.4f} (α = β = {t['alpha']}): **{t['decision']}** after {t['episodes']} episodes "
                  f"({t['safe']} safe).", ""]
    ptab = per_prop_table(rows)
    if ptab:
        lines += ["## Per prop, acted-on evaluations", "", ptab, ""]
    vtab = per_value_table(rows)
    if vtab:
        lines += ["## Per prop and predicted value, against calibration", "", vtab, ""]
    lines += ["What the tests assume: episodes are independent draws of the campaign's seeds and the bound is "
              "fixed before the campaign (p_min^budget); evaluations inside an episode may be correlated "
              "(the bootstrap resamples whole episodes). Holm's correction is over the levels' Theorem 2 "
              "tests.", ""]
    lines += ["## Decisions", "", decisions_table(rows), ""]
    dtab = drift_table(rows)
    if dtab:
        lines += ["## Drift monitor", "", "Level 0: an episode it fired in is a false alarm (the table's stated "
                  "rate: drift_alpha over drift_horizon observations per signal, docs/verification.md); levels 2, 3: "
                  "detection.", "", dtab, ""]
    lines += [f"![{n}]({n}.png)" for n in figs] + ["", "## Episodes", "", episodes_table(doc), ""]
    tmp = out / "report.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(out / "report.md")
    return rows


def recount(out: Path, doc: dict[str, Any]) -> None:
    """Every ok episode's metrics again from its decisions.lcmlog (the campaign's own code). A
    log this code cannot read (an LCM type changed since the campaign ran: its fingerprint no
    longer matches) is a VerifsaError naming the episode and the commit that can read it; nothing
    is rewritten then."""
    import struct

    from verifsa.core.errors import VerifsaError

    from .campaign_episode import PRUNED, EpisodeSpec, controller_of, episode_metrics

    for e in doc["episodes"]:
        if e.get("status") == "ok":
            log = out / e["dir"] / PRUNED
            try:
                e["metrics"] = episode_metrics(log, e["spec"]["task"], controller_of(EpisodeSpec(**e["spec"])))
            except (ValueError, struct.error) as err:  # LCM decode errors only: a bug stays a traceback
                raise VerifsaError(f"{log}: this code cannot read the episode's log ({str(err)[:120]}); "
                                   f"recount it with the commit the campaign ran, {str(doc.get('commit'))[:40]!r}, "
                                   f"whose message types wrote it") from None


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
    from verifsa.core.errors import VerifsaError
    try:
        recount(a.campaign, doc)
    except VerifsaError as e:
        print(f"campaign_report: {e}", file=sys.stderr)
        return 2
    from .campaign import write_results
    write_results(a.campaign, doc)
    print((a.campaign / "report.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
