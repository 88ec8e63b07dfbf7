"""deploy: make run, make replay, the robot's launch configuration.

Importing it puts the generated LCM message package `vf` (gen/lcmtypes/python, `make lcmgen`)
on sys.path, so `python -m deploy.launch` works without PYTHONPATH.
"""

import sys
from pathlib import Path

_LCMTYPES = str(Path(__file__).resolve().parents[1] / "gen" / "lcmtypes" / "python")
if _LCMTYPES not in sys.path:
    sys.path.append(_LCMTYPES)
