# Issue 18's example: "pour water until the cup is full", where pouring needs a cup on the table.
# Under the paper's literal Table 1 the until rule pours whenever the cup is not full, cup or no
# cup; with the guarded acting edges (the default, no `grammar:` key here) it pours only onto a
# cup. tests/test_preconditions.py builds it both ways. The transcript's answers were written by
# the verifsa team in the shapes language models print; they are not a model's output.
name: cup
description: fill the cup with water
glm:
  backend: replay
  transcript: transcript.jsonl
props:
  - name: cup_on_table
    query: a cup on the table
    phrases: [the cup is on the table]
  - name: cup_full
    query: a full cup
    phrases: [the cup is full]
actions:
  - name: pour_water
    id: 1
    phrases: [pour water]
model: model.yaml
specs:
  - name: no_overflow
    ltl: "G (pour_water -> !cup_full)"
assumptions: []
perception:
  thresholds: {true: 0.45, false: 0.2}
n_max: 20
