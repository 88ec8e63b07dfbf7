# The cup's environment: someone may put the cup down or take it away at any step; pouring
# fills a cup on the table and spills onto the table otherwise.
format: verifsa.model/1
kind: factored
vars: [cup_on_table, cup_full]
free: [cup_on_table]
initial: "!cup_full"
actions:
  pour_water:
    - pre: cup_on_table
      set: [cup_full]
    - pre: "!cup_on_table"          # spilt: nothing changes
