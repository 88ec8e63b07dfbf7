"""The keys task.yaml and model.yaml may have, at every level: the one schema the loaders check
(core.yamlio.check_keys), so that a typo is an error and never a silently ignored key.

How a schema reads: a dict maps each allowed key to the schema of its value; `None` is a value
whose reader checks it (a string, a number, a list of strings, ...); a one-element list `[s]`
is a list of mappings each following s, and a one-element tuple `(s,)` one such mapping or a
list of them; the key `ANY` stands for keys the user names (model states, factored actions). Adding a key is one line in the dict it belongs to,
e.g. `"repair": None,` in TASK["glm"]; the reader of its value is separate (core/task.py,
synth/verify/model.py, or the part that owns the section, e.g. deploy/ for `sim` and `run`).
"""

from __future__ import annotations

from typing import Union

Schema = Union[None, dict[str, "Schema"], list["Schema"], tuple["Schema"]]
ANY = "*"      # any key (a name the user chooses); its value follows the schema given for it

TASK: dict[str, Schema] = {
    "name": None,
    "description": None,
    "environment": None,
    "glm": {
        "backend": None,
        "transcript": None,
        "base_url": None,
        "model": None,
        "api_key_env": None,
        "repair": None,            # counterexample-guided repair rounds (synth/repair.py)
        "retries": None,           # re-asks of an unusable answer
    },
    "props": [{
        "name": None,
        "query": None,
        "phrases": None,
    }],
    "actions": [{
        "name": None,
        "id": None,
        "phrases": None,
        "timeout_ms": None,
    }],
    "model": None,
    "specs": [{
        "name": None,
        "ltl": None,
        "assume_a1": None,
        "note": None,
    }],
    "assumptions": None,
    "perception": {
        "calibration": None,
        "thresholds": {
            "true": None,
            "false": None,
        },
        "backend": None,
    },
    "n_max": None,
    "grammar": {                   # Table 1's rule set (docs/grammar.md)
        "guard_preconditions": None,
    },
    "preconditions": None,         # report | enforce: how pre:<action> specs count
    "guarantee": {                 # core/task.py: what the executor does beyond the budget n_max
        "on_budget": None,         # halt (default) | warn
        "on_drift": None,          # halt (default) | warn: when the drift monitor fires (core/drift.py)
        "drift_alpha": None,       # the monitor's false-alarm probability (default 0.01)
        "drift_horizon": None,     # observations per signal drift_alpha covers (default 1000)
    },
    "sim": {                       # read by deploy/stack.py and perception/scenes.py (docs/sim.md)
        "scene": None,
        "red": None,
        "yellow": None,
        "add_rate_per_min": None,
    },
    "run": {                       # read by deploy/launch.py (docs/run.md)
        "end": None,
    },
}

MODEL: dict[str, dict[str, Schema]] = {   # by `kind`
    "explicit": {
        "format": None,
        "kind": None,
        "props": None,
        "states": {ANY: None},
        "initial": None,
        "transitions": [{
            "from": None,
            "to": None,
            "on": None,
        }],
    },
    "factored": {
        "format": None,
        "kind": None,
        "vars": None,
        "initial": None,
        "free": None,
        "invariants": None,
        "actions": {ANY: ({
            "pre": None,
            "set": None,
            "clear": None,
            "free": None,
            "post": None,
        },)},
    },
}
