# deploy/: the launcher behind `make run` and replay behind `make replay`. Included by the Makefile.

DURATION ?=
VIEW     ?=
SUPERVISE ?=
SOAK_S   ?= 3600
LOG      ?=
REPLAY_ARGS ?=

run: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## run TASK in the simulator, hardware in the loop; logs/<run>/ (DURATION=s to stop early, VIEW=1 browser view, SUPERVISE=1 restart failed parts, KEY=file: deployment key, default a new one per run)
	$(PY) -m verifsa.deploy.launch --task $(TASK) $(if $(DURATION),--duration $(DURATION) --duration-ok) $(if $(VIEW),--view) $(if $(SUPERVISE),--supervise) $(if $(KEY),--key $(KEY))

soak: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## SOAK_S=3600 s supervised run, blocks added, level-1 visuals; RSS of every process sampled: logs/<run>/soak.{json,csv,png} (not in make test)
	$(PY) -m verifsa.deploy.soak --task $(TASK) --seconds $(SOAK_S)
.PHONY: soak

replay: $(LCMSTAMP) build/$(TASKNAME)/vf-exec ## replay LOG=logs/<run>/run.lcmlog into a fresh executor, compare decisions (REPLAY_ARGS=--allow-truncated ...)
	@test -n "$(LOG)" || { echo "make replay needs LOG=logs/<run>/run.lcmlog" >&2; exit 2; }
	$(PY) -m verifsa.deploy.replay $(LOG) --task $(TASK) $(REPLAY_ARGS)

FAULTS   ?=

hil-net: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## TASK on three hosts (network namespaces on a bridge), one episode per fault: loss, delay, duplicate, reorder, partition (FAULTS=a,b DURATION=s)
	$(PY) -m verifsa.deploy.hilnet --task $(TASK) $(if $(FAULTS),--faults $(FAULTS)) $(if $(DURATION),--duration $(DURATION))
.PHONY: hil-net

# make campaign: Theorem 2 against closed-loop runs (deploy/campaign.py, docs/campaign.md).
# EPISODES per level, seeds SEED..SEED+EPISODES-1 at every level; JOBS at a time (default: the
# cores); RAY=auto|local|ADDRESS runs one Ray task per episode instead of the local pool;
# STOP=sprt stops a level once its sequential test decides (deploy/campaign.py --stop).
EPISODES ?= 16
# LEVELS is also calibrate-levels' (perception/rules.mk, default all four): the campaign's default
# is CAMPAIGN_LEVELS unless LEVELS is given on the command line or in the environment
CAMPAIGN_LEVELS ?= 0,1,2,3
JOBS     ?=
RAY      ?=
SEED     ?= 1
STOP     ?=
CAMPAIGN_ARGS ?=

campaign: $(LCMSTAMP) build/$(TASKNAME)/vf-exec build/sim/vf-sim ## closed-loop campaign: EPISODES per level at LEVELS, JOBS at a time (RAY=auto|local|ADDRESS, STOP=sprt), campaigns/<id>/
	$(PY) -m verifsa.deploy.campaign --task $(TASK) --episodes $(EPISODES) --levels '$(if $(filter command line environment,$(origin LEVELS)),$(LEVELS),$(CAMPAIGN_LEVELS))' --seed $(SEED) \
	  $(if $(JOBS),--jobs $(JOBS)) $(if $(RAY),--ray $(RAY)) $(if $(STOP),--stop $(STOP)) $(if $(DURATION),--duration $(DURATION)) $(CAMPAIGN_ARGS)
.PHONY: campaign
