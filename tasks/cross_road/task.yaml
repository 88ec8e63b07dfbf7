# The paper's first example ("Crossing Road Example"): GPT-4's answers are in transcript.jsonl.
name: cross_road
description: cross the road at a traffic light
glm:
  backend: replay
  transcript: transcript.jsonl
props:
  - name: at_pedestrian_crossing
    query: a pedestrian standing at the crosswalk
    phrases: [at the pedestrian crossing, the pedestrian is at the crossing]
  - name: traffic_light_is_green
    query: a green traffic light
    phrases: [the traffic light is green, green light, the light is green]
  - name: at_other_side
    query: a pedestrian on the other side of the road
    phrases: [at the other side, on the other side of the road]
actions:
  - name: approach_pedestrian_crossing
    id: 1
    phrases: [approach the pedestrian crossing, approach the crossing]
    timeout_ms: 20000
  - name: cross_road
    id: 2
    phrases: [cross the road]
    timeout_ms: 30000
model: model.yaml
# The paper's literal Table 1, so the controller is the paper's figure `fig: cross` (new tasks
# get the guarded acting edges by default; docs/grammar.md, "Guarded acting edges").
grammar: {guard_preconditions: false}
specs:
  - name: no_cross_on_red
    ltl: "G !(cross_road & !traffic_light_is_green)"
    note: the paper's safety spec
  - name: reach_other_side_from_the_kerb
    ltl: "(!at_pedestrian_crossing & !at_other_side) -> F at_other_side"
    note: >-
      liveness from where the pedestrian starts, away from the crossing; the unconditional
      F at_other_side fails for the paper's controller (q1 waits forever when it starts at the
      crossing), see docs/verification.md
assumptions:
  - "G F traffic_light_is_green"
perception:
  calibration: calibration.json
  # calibrated on the simulator's dataset (calibration.json; the paper's were 0.45 / 0.2)
  thresholds: {true: 0.71, false: 0.29}
  backend: color
# the budget of N_crit the executor keeps (guarantee.on_budget, default halt): a closed-loop run
# waits at the light reading it once per frame, and level 0 needed up to ~220 (docs/campaign.md's
# minimum bound 0.267 at p_min 0.9940; issue 23 re-measured 27..118), so 20 stopped every run in
# BUDGET; 250 covers them, and the printed bound is the lower 0.9945^250 (docs/verification.md)
n_max: 250
sim:
  scene: cross_road
run:
  end: "state == final and at_other_side == 1"
