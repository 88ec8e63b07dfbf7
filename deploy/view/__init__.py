"""The browser view of a run, live (`make run VIEW=1`) or recorded (`verifsa view LOG`): the
controller's diagram with the current state and the last edge taken, the props as T/F/U with
scores and thresholds, N and the running bound, the cameras with the detections, the arm, and
the event log; a time slider for a recorded run. deploy/view/server.py serves it; the page is
the static files in deploy/view/static/ (no build step, nothing fetched from elsewhere)."""
