# The environment of the parcel-sorting station, in the factored form (docs/models.md): one
# state variable per prop, what each action sets or clears, and what the environment may change.
# A parcel's label and seal are properties of the parcel at the scanner: they only change when a
# new parcel arrives, which happens while the belt runs or while the station waits with no parcel.
# Scanning needs a parcel (the PDDL answer's precondition); pushing and rejecting work on any
# parcel at the scanner, sealed or not, so only the controller keeps unsealed parcels out of the
# bin (the specs ship_only_sealed and ship_only_readable check that it does).
format: verifsa.model/1
kind: factored
vars: [parcel_at_scanner, parcel_scanned, label_readable, parcel_sealed]
initial: "!parcel_scanned"
invariants:
  - "!parcel_scanned | parcel_at_scanner"     # only a parcel at the scanner can be scanned
actions:
  noop:
    - pre: "!parcel_at_scanner"                # waiting: a parcel may arrive, any label and seal
      free: [parcel_at_scanner, label_readable, parcel_sealed]
    - pre: parcel_at_scanner                   # a parcel at the scanner stays as it is
  scan_parcel:
    pre: parcel_at_scanner
    set: [parcel_scanned]
  reject_parcel:
    pre: parcel_at_scanner
    clear: [parcel_at_scanner, parcel_scanned]
  push_parcel:
    pre: parcel_at_scanner
    clear: [parcel_at_scanner, parcel_scanned]
  run_belt:                                    # moves the parcel on; the next one may arrive
    clear: [parcel_scanned]
    free: [parcel_at_scanner, label_readable, parcel_sealed]
