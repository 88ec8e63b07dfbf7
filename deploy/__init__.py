"""deploy: make run, make replay, the robot's launch configuration and systemd units."""
