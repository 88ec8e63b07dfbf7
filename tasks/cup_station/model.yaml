# The water station in the factored form (docs/models.md). Cups may arrive on the shelf at any
# step; placing one puts an empty cup at the station; a pour fills a cup at the station by half
# (so it may or may not be full after one) and spills with no cup there; removing takes the cup
# at the station away.
format: verifsa.model/1
kind: factored
vars: [cup_on_shelf, cup_at_station, cup_full]
free: [cup_on_shelf]
initial: "!cup_at_station & !cup_full"
invariants:
  - "!cup_full | cup_at_station"      # only a cup at the station is judged full
actions:
  place_cup:
    - pre: "cup_on_shelf & !cup_at_station"
      set: [cup_at_station]
      clear: [cup_full]
    - pre: "!cup_on_shelf | cup_at_station"   # nothing to take, or the station is taken: nothing changes
  pour_water:
    - pre: cup_at_station
      free: [cup_full]
    - pre: "!cup_at_station"                  # spilt: nothing changes
  remove_cup:
    - pre: cup_at_station
      clear: [cup_at_station, cup_full]
    - pre: "!cup_at_station"
