"""The names a task gives its propositions, actions and model states: identifiers, the same in
task.yaml, the grammar's steps, PDDL, Promela and the C table (docs/design.md section 2)."""

from __future__ import annotations

import re

NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
