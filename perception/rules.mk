# perception/: labelled sim data, cnn training, calibration (issue 6). Included by the Makefile.
#   make perception-data        render the labelled datasets (vf-sim dataset mode, variation on)
#   make perception-calibrate   calibrate the color backend: tasks/<t>/calibration.json + .png
#   make perception-train       train the cnn backend: perception/weights/<scene>_<camera>.onnx
#   make perception-calibrate-cnn   calibrate the cnn backend: tasks/<t>/calibration.cnn.json
#   make calibrate-levels TASK=..   per difficulty level: tasks/<t>/calibration[.cnn].L<k>.json
# Seeds: cal (calibration) 21, train 11, val (bench) 2; the color rules were fitted on seeds 1
# and 5, so the calibration set is frames the rules have never seen.

PERC_DATA   := build/perception/data
# target accuracy, on the Clopper-Pearson lower bounds, per scene (cross_road reaches 0.99)
PERC_TARGET_red_blocks := 0.995
PERC_TARGET_cross_road := 0.99
PERC_TARGET_CNN_red_blocks := 0.98
PERC_TARGET_CNN_cross_road := 0.995
PERC_SCENES := red_blocks cross_road
PERC_PY      = PYTHONPATH=$(CURDIR)/gen/lcmtypes/python $(PY) -m verifsa.perception

# $(call perc_dataset,scene,purpose,seed,frames)
define perc_dataset
$(PERC_DATA)/$(1)_$(2)/labels.jsonl: $(SIM_BIN)
	rm -rf $$(@D)
	$(SIM_BIN) dataset --scene $(1) --n $(4) --seed $(3) --out $$(@D) --variation on
endef
$(eval $(call perc_dataset,red_blocks,cal,21,2000))
$(eval $(call perc_dataset,red_blocks,train,11,2000))
$(eval $(call perc_dataset,red_blocks,val,2,600))
$(eval $(call perc_dataset,cross_road,cal,21,800))
$(eval $(call perc_dataset,cross_road,train,11,1200))
$(eval $(call perc_dataset,cross_road,val,2,300))

PERC_SETS := $(foreach s,$(PERC_SCENES),$(foreach p,cal train val,$(PERC_DATA)/$(s)_$(p)/labels.jsonl))

.PHONY: perception-data perception-calibrate perception-train perception-calibrate-cnn
perception-data: $(PERC_SETS) ## render perception's labelled datasets (sim dataset mode)

perception-calibrate: $(LCMSTAMP) $(foreach s,$(PERC_SCENES),$(PERC_DATA)/$(s)_cal/labels.jsonl) ## calibrate the color backend (tasks/*/calibration.json)
	$(foreach s,$(PERC_SCENES),$(PERC_PY) calibrate --task tasks/$(s) --backend color \
	  --data $(PERC_DATA)/$(s)_cal --target-accuracy $(PERC_TARGET_$(s)) --on-lower &&) true

perception-train: $(LCMSTAMP) $(foreach s,$(PERC_SCENES),$(PERC_DATA)/$(s)_train/labels.jsonl) ## train the cnn backend (perception/weights)
	$(foreach s,$(PERC_SCENES),$(PERC_PY) train-cnn --task tasks/$(s) --data $(PERC_DATA)/$(s)_train \
	  --recipe "$(SIM_BIN) dataset --scene $(s) --seed 11 --variation on (perception/rules.mk)" &&) true

perception-calibrate-cnn: $(LCMSTAMP) $(foreach s,$(PERC_SCENES),$(PERC_DATA)/$(s)_cal/labels.jsonl) ## calibrate the cnn backend (tasks/*/calibration.cnn.json)
	$(foreach s,$(PERC_SCENES),$(PERC_PY) calibrate --task tasks/$(s) --backend cnn \
	  --data $(PERC_DATA)/$(s)_cal --target-accuracy $(PERC_TARGET_CNN_$(s)) --on-lower &&) true

# The benchmarks compare the backends on the validation sets.
BENCH_DEPS += $(foreach s,$(PERC_SCENES),$(PERC_DATA)/$(s)_val/labels.jsonl)

# Difficulty levels (vf-sim --level, docs/sim.md; docs/perception.md "Calibration per level"):
# per level K, LEVEL_FRAMES rest-pose frames (vf-sim dataset --poses rest: the arm at rest after
# an action's DONE, both cameras in turn) from seed 10000 + K (campaign seeds stay below 10000),
# scored at the thresholds of the task's calibration of each backend:
# tasks/<t>/calibration.L<K>.json (+ .png) for the task's backend, calibration.<b>.L<K>.json for
# another; then the table and one accuracy-vs-threshold figure per backend in docs/img/.
LEVELS          ?= 0 1 2 3
LEVEL_FRAMES    ?= 600
LEVEL_BACKENDS  ?= color cnn
LEVEL_SCENE     ?= $(TASKNAME)
# vf-sim's scene flags: --scene-file gen/<t>/scene.vfs for a task with a scene.yaml (issue 26),
# else --scene LEVEL_SCENE
LEVEL_SIM_ARGS   = $$(if [ -f $(TASK)/scene.yaml ]; then $(PY) -m verifsa.core.scene sim-args $(TASK); else echo --scene $(LEVEL_SCENE); fi)
LEVEL_DATA      := build/perception/levels
LEVEL_SEED_BASE := 10000

.PHONY: calibrate-levels
calibrate-levels: $(LCMSTAMP) $(SIM_BIN) ## per-level calibrations of TASK (rest poses, seeds 10000+K): tasks/<t>/calibration[.cnn].L<K>.json
	set -e; for k in $(LEVELS); do \
	  d=$(LEVEL_DATA)/$(TASKNAME)_L$$k; rm -rf $$d.tmp; \
	  $(SIM_BIN) dataset $(LEVEL_SIM_ARGS) --n $(LEVEL_FRAMES) --seed $$(($(LEVEL_SEED_BASE) + k)) \
	    --level $$k --variation on --poses rest --out $$d.tmp; \
	  rm -rf $$d; mv $$d.tmp $$d; \
	  for b in $(LEVEL_BACKENDS); do $(PY) -m verifsa.perception calibrate --task $(TASK) --backend $$b --data $$d --level $$k; done; \
	done
	$(PY) -m verifsa.perception levels --task $(TASK) --backends "$$(echo $(LEVEL_BACKENDS) | tr ' ' ,)" --plot-dir docs/img

# Any task (issue 26): the color backend calibrated on CAL_FRAMES rest-pose frames (vf-sim dataset
# --poses rest, variation on) of the task's scene, its scene.yaml's or the built-in one, from seed
# CAL_SEED (10020: above the campaigns' 1..9999 and apart from the levels' 10000 + K, docs/sim.md
# "Seed ranges"), thresholds chosen for CAL_TARGET on the Clopper-Pearson lower bounds. Then copy
# t and f into task.yaml's perception.thresholds and make gen (the table binds the file's digest).
CAL_FRAMES ?= 1200
CAL_SEED   ?= 10020
CAL_TARGET ?= 0.99
CAL_ARGS   ?= --target-accuracy $(CAL_TARGET) --on-lower   # or the task's own: CAL_ARGS="--t 0.45 --f 0.2"
.PHONY: calibrate
calibrate: $(LCMSTAMP) $(SIM_BIN) ## calibrate TASK's color backend on its scene (CAL_FRAMES rest-pose frames): tasks/<t>/calibration.json + .png
	set -e; d=$(PERC_DATA)/$(TASKNAME)_calibrate; rm -rf $$d.tmp; \
	$(SIM_BIN) dataset $(LEVEL_SIM_ARGS) --n $(CAL_FRAMES) --seed $(CAL_SEED) --variation on --poses rest --out $$d.tmp; \
	rm -rf $$d; mv $$d.tmp $$d; \
	$(PERC_PY) calibrate --task $(TASK) --backend color --data $$d $(CAL_ARGS)
