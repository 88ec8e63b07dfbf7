"""verifsa.core: what every room stands on (docs/design.md): task packages (task, keys, yamlio,
names), the calibration file (calibration), the schema hash and calibration digest (schema),
errors, JSON lines (jsonl), statistics (stats), progress lines (progress) and the deployment key
(authkey)."""
