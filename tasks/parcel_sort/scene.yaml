# The parcel-sorting station's world for vf-sim and perception (issue 26; docs/sim.md,
# "Declarative scenes"): no C of its own. Parcels arrive one at a time at the scanner on the
# table; each has a shipping label (a magenta sticker) or not, is sealed (a blue tape) or not, and shows a
# green mark once scanned. The arm scans in place, rejects a parcel onto the reject area, or
# pushes it to the shipping bin; run_belt moves a parcel on past the scanner.
format: verifsa.scene/1
table: {centre: [0.55, 0.0], size: [0.70, 0.90], height: 0.40}
regions:
  scanner: {box: [0.47, -0.07, 0.63, 0.07], colour: [0.22, 0.22, 0.24]}
  bin: {box: [0.35, 0.19, 0.75, 0.44], colour: [0.30, 0.30, 0.34]}
  reject: {box: [0.35, -0.44, 0.75, -0.19], colour: [0.42, 0.40, 0.38]}
  belt_out: {box: [0.72, -0.12, 0.89, 0.12], colour: [0.26, 0.26, 0.27]}
classes:
  parcel:
    shape: box
    size: [0.05, 0.04, 0.03]
    colour: [0.74, 0.50, 0.26]
    attributes:
      label:
        initial: {p_true: 0.75}
        show: {shape: box, size: [0.016, 0.026, 0.001], pos: [-0.027, 0.0, 0.0305], colour: [0.85, 0.12, 0.70]}
      sealed:
        initial: {p_true: 0.75}
        show: {shape: box, size: [0.007, 0.039, 0.001], pos: [0.004, 0.0, 0.0305], colour: [0.12, 0.30, 0.90]}
      scanned:
        initial: 0
        show: {shape: box, size: [0.011, 0.012, 0.001], pos: [0.030, 0.0, 0.0305], colour: [0.10, 0.85, 0.20]}
objects:
  - {class: parcel, count: 8}
arm: {home: [0.22, 0.0, 0.62], speed: 0.6, clearance: 0.06}
cameras:
  overhead: {pos: [0.55, 0.0, 1.30], lookat: [0.55, 0.0, 0.40], up: [1, 0, 0], fovy: 50}
props:
  parcel_at_scanner: any parcel in region scanner
  parcel_scanned: any parcel in region scanner with scanned >= 0.5
  label_readable: any parcel in region scanner with label >= 0.5
  parcel_sealed: any parcel in region scanner with sealed >= 0.5
actions:
  scan_parcel: {do: ramp, object: any parcel in region scanner, attribute: scanned, value: 1, duration: 1.0}
  reject_parcel: {do: place, object: any parcel in region scanner, region: reject}
  push_parcel: {do: push, object: any parcel in region scanner, region: bin}
  run_belt: {do: push, object: any parcel in region scanner, region: belt_out, optional: true, duration: 0.5}
disturbances:
  - appear: parcel
    region: scanner
    rate_per_min: 30
    when: not any parcel in region scanner
    idle_s: 1.0
    total: 6
    attributes: {label: {p_true: 0.7}, sealed: {p_true: 0.7}}
counters:
  shipped: {count: parcel, in: bin}
  rejected: {count: parcel, in: reject}
  passed: {count: parcel, in: belt_out}
  sorted: {count: parcel, in: [bin, reject, belt_out]}
end: sorted == 6
