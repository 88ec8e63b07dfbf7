"""perception: camera frames to calibrated three-valued propositions (docs/design.md sections 5, 7, 9).

Modules: evalprop (Algorithm 1), stats (Clopper–Pearson), calibration (curves, thresholds,
calibration.json), plot (fig: stats), scenes (camera per prop, colour rules), frames, backend
(the interface) with color / cnn / openvocab, train_cnn, perceiver (frames -> props_t logic),
node (the LCM process), draw (fig: arm-obs), dataset (the sim's labelled frames), synthetic
(drawn test frames), cli (`python -m verifsa.perception`).
"""
