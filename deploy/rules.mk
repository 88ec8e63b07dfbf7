# deploy/: the launcher behind `make run` and replay behind `make replay`. Included by the Makefile.

DURATION ?=
LOG      ?=
REPLAY_ARGS ?=

run: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## run TASK in the simulator, hardware in the loop; logs/<run>/ (DURATION=s to stop early)
	$(PY) -m deploy.launch --task $(TASK) $(if $(DURATION),--duration $(DURATION) --duration-ok)

replay: $(LCMSTAMP) build/$(TASKNAME)/vf-exec ## replay LOG=logs/<run>/run.lcmlog into a fresh executor, compare decisions (REPLAY_ARGS=--allow-truncated ...)
	@test -n "$(LOG)" || { echo "make replay needs LOG=logs/<run>/run.lcmlog" >&2; exit 2; }
	$(PY) -m deploy.replay $(LOG) --task $(TASK) $(REPLAY_ARGS)
