# tests/test_verify_critical.py: a door that one action closes. People come and go at every step,
# and the door may be opened on every step that waits. Under A1 the door closer
# (`door_open & !person_near -> close_door`, else noop) never closes on a person; the proof needs
# A1 for person_near (a wrong F closes on one) but not for door_open (a wrong T closes a closed
# door, which harms nobody): one critical pair and one that is not.
format: verifsa.model/1
kind: explicit
props: [door_open, person_near]
states:
  s10: "door_open & !person_near"
  s11: "door_open & person_near"
  s00: "!door_open & !person_near"
  s01: "!door_open & person_near"
initial: all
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
  - {from: s00, to: s00, on: close_door}
  - {from: s00, to: s01, on: close_door}
  - {from: s01, to: s01, on: close_door}
