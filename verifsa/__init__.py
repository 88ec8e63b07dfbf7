"""verifsa: one namespace over the project's Python rooms.

The rooms stay top-level folders of the layout (core/, synth/, perception/, deploy/); the links in
this folder put them under one package, so that they import as verifsa.core, verifsa.synth,
verifsa.perception and verifsa.deploy and nothing installs a generic top-level name. Arrows run
one way: core imports no room; synth, perception and deploy import core; deploy imports synth and
perception; perception imports nothing of synth (tests/test_rooms.py checks all of this).
"""

__version__ = "0.1.0"
