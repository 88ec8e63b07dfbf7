# A task package written only in YAML (issue 26): its world is scene.yaml, so it needs no C and
# no perception code of its own. Cups arrive on a shelf; the arm places one at the water
# station, pours until it is full, and removes it to the tray. The transcript's answers were
# written by the verifsa team in the shapes language models print (a numbered list after a
# preamble, PDDL with and without fences, upper case); they are not a model's output.
name: cup_station
description: fill cups at the water station
glm:
  backend: replay
  transcript: transcript.jsonl
props:
  - name: cup_on_shelf
    query: a cup waiting on the shelf
    phrases: [a cup is on the shelf, a cup to be on the shelf]
  - name: cup_at_station
    query: a cup at the water station
    phrases: [the cup is at the station]
  - name: cup_full
    query: a full cup of water
    phrases: [the cup is full]
actions:
  - name: place_cup
    id: 1
    phrases: [place the cup at the station]
  - name: pour_water
    id: 2
    phrases: [pour water]
  - name: remove_cup
    id: 3
    phrases: [remove the cup]
model: model.yaml
specs:
  - name: pour_only_into_a_cup
    ltl: "G !(pour_water & !cup_at_station)"
  - name: remove_only_full_cups
    ltl: "G !(remove_cup & !cup_full)"
assumptions: []
perception:
  calibration: calibration.json
  thresholds: {true: 0.45, false: 0.2}   # calibration.json at these: make calibrate TASK=tasks/cup_station CAL_ARGS="--t 0.45 --f 0.2"
n_max: 40
