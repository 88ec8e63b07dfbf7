# The water station's world for vf-sim and perception (issue 26; docs/sim.md, "Declarative
# scenes"). Red cups wait on the shelf; the station is the dark square in the middle; the tray
# takes the served cups. A cup's fill level is a blue water column inside it (a little wider than
# the cup, so the side camera sees it rise); the water evaporates slowly.
format: verifsa.scene/1
table: {centre: [0.55, 0.0], size: [0.70, 0.90], height: 0.40}
regions:
  shelf: {box: [0.30, -0.42, 0.50, -0.22], colour: [0.45, 0.42, 0.40]}
  station: {box: [0.50, -0.06, 0.62, 0.06], colour: [0.22, 0.22, 0.24]}
  tray: {box: [0.60, 0.22, 0.85, 0.42], colour: [0.30, 0.30, 0.34]}
classes:
  cup:
    shape: cylinder
    size: [0.035, 0.045]
    colour: [0.80, 0.16, 0.12]
    attributes:
      fill:
        initial: 0
        level: {shape: cylinder, size: [0.0365, 0.04], pos: [0, 0, 0], colour: [0.15, 0.35, 0.90]}
objects:
  - {class: cup, count: 1, at: shelf}
  - {class: cup, count: 3}
arm: {home: [0.22, 0.0, 0.62], speed: 0.6, clearance: 0.06}
cameras:
  overhead: {pos: [0.55, 0.0, 1.30], lookat: [0.55, 0.0, 0.40], up: [1, 0, 0], fovy: 50}
  side: {pos: [0.95, 0.0, 0.47], lookat: [0.56, 0.0, 0.445], fovy: 30}
props:
  cup_on_shelf: any cup in region shelf
  cup_at_station: any cup in region station
  cup_full: {holds: any cup in region station with fill >= 0.9, camera: side}
actions:
  place_cup: {do: place, object: any cup in region shelf, region: station}
  pour_water: {do: ramp, object: any cup in region station, attribute: fill, by: 0.5, duration: 1.5}
  remove_cup: {do: place, object: any cup in region station, region: tray}
disturbances:
  - appear: cup
    region: shelf
    rate_per_min: 12
    when: not any cup in region shelf
    total: 2
  - drift: fill
    of: cup
    rate_per_s: -0.002
counters:
  waiting: {count: cup, in: shelf}
  served: {count: cup, in: tray}
end: served == 3
