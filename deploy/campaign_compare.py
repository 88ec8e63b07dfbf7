"""`python -m verifsa.deploy.campaign_compare A B`: how often two campaigns with the same seeds agree.

Episodes are matched by (level, seed). For each pair that ran in both, it compares the spec
outcome (safe), whether the task completed, the sequence of actions commanded, the decisions
on certain evaluations and those with a wrong prop, and the uncertain halts, and prints how
many pairs agree on each. It compares decisions, not N (per prop evaluation since format
verifsa.campaign/2), so a /2 campaign can be set against a /1 one, whose n and a1 counted
decisions. The seeded part
of an episode is the scene (vf-sim --seed) and the camera's noise; what is not seeded is the
scheduling of four processes on a shared machine: which frame is the first captured after a
DONE, how old the props are when the executor decides (staleness makes halts), so N and the
halts can differ where the action sequence does not (docs/campaign.md, "Reproducibility").
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Sequence

KEYS = ("safe", "completed", "actions", "n_decisions", "a1_decisions", "halts")


def _key(e: dict[str, Any]) -> tuple[int, int]:
    return int(e["spec"]["level"]), int(e["spec"]["seed"])


def _values(e: dict[str, Any], fmt: str) -> dict[str, Any]:
    m = e["metrics"]
    per_decision = fmt == "verifsa.campaign/1"   # /1's n and a1 counted decisions
    return {"safe": m["safe"], "completed": e.get("completed"), "actions": m["actions"],
            "n_decisions": m["n"] if per_decision else m["n_decisions"],
            "a1_decisions": m["a1"] if per_decision else m["a1_decisions"], "halts": m["halts"]}


def compare(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    ea = {_key(e): e for e in a["episodes"] if e["status"] == "ok"}
    eb = {_key(e): e for e in b["episodes"] if e["status"] == "ok"}
    both = sorted(set(ea) & set(eb))
    per_level: dict[int, dict[str, int]] = {}
    differ: list[dict[str, Any]] = []
    for k in both:
        va, vb = _values(ea[k], a.get("format", "")), _values(eb[k], b.get("format", ""))
        row = per_level.setdefault(k[0], {"pairs": 0, **{x: 0 for x in KEYS}})
        row["pairs"] += 1
        for x in KEYS:
            row[x] += va[x] == vb[x]
        if va["actions"] != vb["actions"] or va["safe"] != vb["safe"]:
            differ.append({"level": k[0], "seed": k[1], "a": va, "b": vb})
    return {"pairs": len(both), "per_level": per_level, "differ": differ}


def markdown(c: dict[str, Any]) -> str:
    out = ["| level | pairs | same safe | same completed | same actions | same decisions | same decisions with a wrong prop | same halts |",
           "|---|---|---|---|---|---|---|---|"]
    for k, r in sorted(c["per_level"].items()):
        out.append(f"| {k} | {r['pairs']} | " + " | ".join(str(r[x]) for x in KEYS) + " |")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2:
        print("usage: python -m verifsa.deploy.campaign_compare CAMPAIGN_A CAMPAIGN_B (folders or results.json)", file=sys.stderr)
        return 2
    docs = []
    for p in map(Path, args):
        f = p / "results.json" if p.is_dir() else p
        try:
            docs.append(json.loads(f.read_text()))
        except (OSError, ValueError) as e:
            print(f"campaign_compare: {str(f)[:200]}: {str(e)[:200]}", file=sys.stderr)
            return 2
    c = compare(docs[0], docs[1])
    print(markdown(c))
    for d in c["differ"]:
        print(f"level {d['level']} seed {d['seed']}: {d['a']} vs {d['b']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
