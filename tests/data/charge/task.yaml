# Issue 13's "charge the robot": conditions with and / or / not after `wait until` and `after`.
# Both are conditions over the props below, so they are the guards themselves and no event is
# asked about (the transcript has no answer for one: replay would fail if one were asked). The
# transcript's answers were written by the verifsa team; they are not a model's output.
name: charge
description: charge the robot
glm:
  backend: replay
  transcript: transcript.jsonl
props:
  - name: robot_docked
    query: a robot at its charging dock
    phrases: [the robot is docked]
  - name: battery_full
    query: a full battery
    phrases: [the battery is full]
  - name: task_urgent
    query: an urgent task
    phrases: [the task is urgent]
actions:
  - name: charge_battery
    id: 1
    phrases: [charge the battery]
  - name: return_to_work
    id: 2
    phrases: [return to work]
model: model.yaml
specs:
  - name: leave_charged_or_urgent
    ltl: "G (return_to_work -> battery_full | task_urgent)"
assumptions: []
perception:
  thresholds: {true: 0.45, false: 0.2}
n_max: 20
