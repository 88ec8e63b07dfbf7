# verifsa's own example: a parcel-sorting station whose steps use the keywords the paper's two
# examples do not (wait ... then, or, not, no, until). The transcript's answers were written by
# the verifsa team in the shapes language models print (fenced PDDL, missing parentheses, upper
# case), to exercise the parser; they are not a model's output.
name: parcel_sort
description: sort parcels at a scanner on a conveyor belt
glm:
  backend: replay
  transcript: transcript.jsonl
props:
  - name: parcel_at_scanner
    query: a parcel under the scanner
    phrases: [a parcel is at the scanner, parcel is at the scanner]
  - name: parcel_scanned
    query: a scanned parcel
    phrases: [the parcel is scanned]
  - name: label_readable
    query: a readable shipping label
    phrases: [the label is readable]
  - name: parcel_sealed
    query: a sealed parcel
    phrases: [the parcel is sealed]
actions:
  - name: scan_parcel
    id: 1
    phrases: [scan the parcel]
  - name: reject_parcel
    id: 2
    phrases: [reject the parcel]
  - name: push_parcel
    id: 3
    phrases: [push the parcel]
  - name: run_belt
    id: 4
    phrases: [run the belt]
model: model.yaml
# The literal Table 1, as when this task was written (new tasks get the guarded acting edges
# by default; docs/grammar.md). Its controller is the same under both: scanning's precondition
# is the event it waits for, and run_belt's is true.
grammar: {guard_preconditions: false}
specs:
  - name: ship_only_sealed
    ltl: "G !(push_parcel & !parcel_sealed)"
  - name: ship_only_readable
    ltl: "G !(push_parcel & !label_readable)"
assumptions: []
perception:
  calibration: calibration.json
  thresholds: {true: 0.4, false: 0.28}   # calibration.json: make calibrate TASK=tasks/parcel_sort
n_max: 30
