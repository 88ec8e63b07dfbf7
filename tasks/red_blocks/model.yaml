# The paper's figure `fig: arm-model`: the environment of the robot-arm task. It requires a
# block to be targeted before its colour is classified, and placed or left only after that.
# State labels give (block_targeted, block_red, block_yellow); block_on_table is not
# labelled, so the environment chooses it freely at every step.
format: verifsa.model/1
kind: explicit
props: [block_targeted, block_red, block_yellow]
states:
  s100: "block_targeted & !block_red & !block_yellow"
  s110: "block_targeted & block_red & !block_yellow"
  s101: "block_targeted & !block_red & block_yellow"
  s010: "!block_targeted & block_red & !block_yellow"
  s001: "!block_targeted & !block_red & block_yellow"
initial: all
transitions:
  - {from: s100, to: s100, on: "!classify_color"}
  - {from: s100, to: s110, on: classify_color}
  - {from: s100, to: s101, on: classify_color}
  - {from: s110, to: s110, on: "!place_block & !leave_block"}
  - {from: s110, to: s010, on: place_block}
  - {from: s110, to: s010, on: leave_block}
  - {from: s101, to: s101, on: "!place_block & !leave_block"}
  - {from: s101, to: s001, on: place_block}
  - {from: s101, to: s001, on: leave_block}
  - {from: s010, to: s010, on: "!target_one_block"}
  - {from: s010, to: s100, on: target_one_block}
  - {from: s001, to: s001, on: "!target_one_block"}
  - {from: s001, to: s100, on: target_one_block}
