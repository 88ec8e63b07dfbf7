# deploy/: the launcher behind `make run` and replay behind `make replay`. Included by the Makefile.

DURATION ?=
VIEW     ?=
LOG      ?=
REPLAY_ARGS ?=

run: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## run TASK in the simulator, hardware in the loop; logs/<run>/ (DURATION=s to stop early, VIEW=1 browser view)
	$(PY) -m deploy.launch --task $(TASK) $(if $(DURATION),--duration $(DURATION) --duration-ok) $(if $(VIEW),--view)

replay: $(LCMSTAMP) build/$(TASKNAME)/vf-exec ## replay LOG=logs/<run>/run.lcmlog into a fresh executor, compare decisions (REPLAY_ARGS=--allow-truncated ...)
	@test -n "$(LOG)" || { echo "make replay needs LOG=logs/<run>/run.lcmlog" >&2; exit 2; }
	$(PY) -m deploy.replay $(LOG) --task $(TASK) $(REPLAY_ARGS)

FAULTS   ?=

hil-net: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## TASK on three hosts (network namespaces on a bridge), one episode per fault: loss, delay, duplicate, reorder, partition (FAULTS=a,b DURATION=s)
	$(PY) -m deploy.hilnet --task $(TASK) $(if $(FAULTS),--faults $(FAULTS)) $(if $(DURATION),--duration $(DURATION))
.PHONY: hil-net
