# The robot's environment: tasks become urgent or not at any step; charging fills the battery at
# the dock; returning to work leaves the dock, and the robot comes back with any charge.
format: verifsa.model/1
kind: factored
vars: [robot_docked, battery_full, task_urgent]
free: [task_urgent]
actions:
  noop:
    - pre: "!robot_docked"
      free: [robot_docked, battery_full]
    - pre: robot_docked
  charge_battery:
    pre: robot_docked
    set: [battery_full]
  return_to_work:
    pre: robot_docked
    clear: [robot_docked]
