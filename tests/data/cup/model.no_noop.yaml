# The cup's environment as an explicit model that forgets what the world does while the
# controller waits once the cup is full: s11 has no noop transition. The controller waits
# there (its final state, or UNC), the executor neither acts nor faults, and the proof would
# end at that step; tests/test_verify_model.py checks that gen fails with the path to it
# (issue 25, item 7).
format: verifsa.model/1
kind: explicit
props: [cup_on_table, cup_full]
states:
  s00: "!cup_on_table & !cup_full"
  s10: "cup_on_table & !cup_full"
  s11: "cup_on_table & cup_full"
initial: [s00]
transitions:
  - {from: s00, to: s00, on: noop}
  - {from: s00, to: s10, on: noop}
  - {from: s00, to: s00, on: pour_water}
  - {from: s10, to: s10, on: noop}
  - {from: s10, to: s11, on: pour_water}
