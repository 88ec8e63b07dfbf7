# The paper's figure `fig: cross-tl-model`: the environment of "crossing the road".
# State labels give (at_pedestrian_crossing, traffic_light_is_green, at_other_side);
# violet edges are approach_pedestrian_crossing, orange edges cross_road, black edges noop.
format: verifsa.model/1
kind: explicit
props: [at_pedestrian_crossing, traffic_light_is_green, at_other_side]
states:
  s000: "!at_pedestrian_crossing & !traffic_light_is_green & !at_other_side"
  s100: "at_pedestrian_crossing & !traffic_light_is_green & !at_other_side"
  s010: "!at_pedestrian_crossing & traffic_light_is_green & !at_other_side"
  s001: "!at_pedestrian_crossing & !traffic_light_is_green & at_other_side"
  s110: "at_pedestrian_crossing & traffic_light_is_green & !at_other_side"
  s101: "at_pedestrian_crossing & !traffic_light_is_green & at_other_side"
  s011: "!at_pedestrian_crossing & traffic_light_is_green & at_other_side"
  s111: "at_pedestrian_crossing & traffic_light_is_green & at_other_side"
initial: all
transitions:
  - {from: s000, to: s000, on: noop}
  - {from: s000, to: s100, on: approach_pedestrian_crossing}
  - {from: s000, to: s010, on: noop}
  - {from: s000, to: s001, on: cross_road}
  - {from: s100, to: s100, on: noop}
  - {from: s100, to: s110, on: noop}
  - {from: s100, to: s101, on: cross_road}
  - {from: s010, to: s010, on: noop}
  - {from: s010, to: s110, on: approach_pedestrian_crossing}
  - {from: s010, to: s011, on: cross_road}
  - {from: s010, to: s000, on: noop}
  - {from: s001, to: s001, on: noop}
  - {from: s001, to: s101, on: approach_pedestrian_crossing}
  - {from: s001, to: s011, on: noop}
  - {from: s110, to: s110, on: noop}
  - {from: s110, to: s111, on: cross_road}
  - {from: s110, to: s100, on: noop}
  - {from: s101, to: s101, on: noop}
  - {from: s101, to: s111, on: noop}
  - {from: s011, to: s011, on: noop}
  - {from: s011, to: s111, on: approach_pedestrian_crossing}
  - {from: s011, to: s001, on: noop}
  - {from: s111, to: s111, on: noop}
  - {from: s111, to: s101, on: noop}
