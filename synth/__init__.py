"""verifsa synth: task text -> language-model steps -> finite-state controller -> proof -> C table."""

__version__ = "0.1.0"
