# The paper's second example ("Robot Arm Manipulation"): GPT-4's answers are in transcript.jsonl.
name: red_blocks
description: place all the red blocks off the table.
environment: there are unknown numbers of red blocks and yellow blocks on the table initially. Someone may randomly add a red block or yellow block to the table.
glm:
  backend: replay
  transcript: transcript.jsonl
props:
  - name: block_on_table
    query: a block on the table
    phrases: [a block is on the table, there is a block on the table]
  - name: block_targeted
    query: a block under the wrist camera
    phrases: [the block is targeted, a block is targeted]
  - name: block_red
    query: a red block
    phrases: [the block is red]
  - name: block_yellow
    query: a yellow block
    phrases: [the block is yellow]
actions:
  - name: target_one_block
    id: 1
    phrases: [target one block]
    timeout_ms: 20000
  - name: classify_color
    id: 2
    phrases: [classify the color, classify the color of the targeted block]
    timeout_ms: 20000
  - name: place_block
    id: 3
    phrases: [place the block, place it]
    timeout_ms: 30000
  - name: leave_block
    id: 4
    phrases: [leave the block, leave it]
    timeout_ms: 20000
model: model.yaml
# The paper's literal Table 1, so the controller is the paper's figure `fig: arm` (new tasks
# get the guarded acting edges by default; docs/grammar.md, "Guarded acting edges").
grammar: {guard_preconditions: false}
specs:
  - name: never_place_yellow
    ltl: "G !(place_block & block_yellow)"
    note: the paper's safety spec (printed there as "¬place ∧ yellow")
  - name: place_only_red
    ltl: "G (place_block -> block_red)"
    note: only blocks classified red are ever placed
assumptions: []
perception:
  calibration: calibration.json
  # calibrated on the simulator's dataset (calibration.json; the paper's were 0.45 / 0.2)
  thresholds: {true: 0.81, false: 0.48}
  backend: color
n_max: 40
sim:
  scene: red_blocks
  red: 3
  yellow: 2
  add_rate_per_min: 1.0
run:
  end: "red_on_table == 0 and mode != WAIT_ACTION"
