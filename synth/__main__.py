"""`python -m verifsa.synth` is the `verifsa` command."""

import sys

from .cli import main

sys.exit(main())
