# tests/test_verify_critical.py: the door of model.yaml, but closing a closed door jams it (j0,
# j1: closed, and only close_door moves on; no noop). No safety spec needs door_open held to A1
# (closing a closed door harms nobody), but a wrong T at a closed door reaches a jammed door,
# where the closer waits and the model cannot: a waiting dead end (synth/verify/check.py
# check_waits), so the pair is critical for the runs to stay inside the proof.
format: verifsa.model/1
kind: explicit
props: [door_open, person_near]
states:
  s10: "door_open & !person_near"
  s11: "door_open & person_near"
  s00: "!door_open & !person_near"
  s01: "!door_open & person_near"
  j0: "!door_open & !person_near"
  j1: "!door_open & person_near"
initial: [s10, s11, s00, s01]
transitions:
  - {from: s10, to: s10, on: noop}
  - {from: s10, to: s11, on: noop}
  - {from: s10, to: s00, on: noop}
  - {from: s10, to: s01, on: noop}
  - {from: s11, to: s10, on: noop}
  - {from: s11, to: s11, on: noop}
  - {from: s11, to: s00, on: noop}
  - {from: s11, to: s01, on: noop}
  - {from: s00, to: s10, on: noop}
  - {from: s00, to: s11, on: noop}
  - {from: s00, to: s00, on: noop}
  - {from: s00, to: s01, on: noop}
  - {from: s01, to: s10, on: noop}
  - {from: s01, to: s11, on: noop}
  - {from: s01, to: s00, on: noop}
  - {from: s01, to: s01, on: noop}
  - {from: s10, to: s00, on: close_door}
  - {from: s10, to: s01, on: close_door}
  - {from: s11, to: s01, on: close_door}
  - {from: s00, to: j0, on: close_door}
  - {from: s01, to: j1, on: close_door}
  - {from: j0, to: j0, on: close_door}
  - {from: j1, to: j1, on: close_door}
