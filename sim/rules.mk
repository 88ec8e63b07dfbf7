# sim/: the MuJoCo 2.2 simulator (issue 5). Included by the top-level Makefile.
#   make build/sim/vf-sim     the simulator binary
# MuJoCo 2.2.2 from Debian libmujoco-dev (/usr/include/mujoco, libmujoco.so), headless GL from
# OSMesa and EGL (Mesa llvmpipe), liblcm from the pinned .venv (it needs the system glib). The CAN
# protocol (CAN_SRC, CAN_HDR) comes from the can/ room (can/rules.mk), shared with runtime/.

SIM_BIN     := build/sim/vf-sim
SIM_SRC     := $(addprefix sim/,main.c mode_run.c mode_script.c mode_dataset.c mode_bench.c mode_info.c frames.c args.c json.c world.c arm.c render.c image.c png.c firmware.c lcm_io.c \
                 scene_blocks.c scene_road.c scene_decl.c can_endpoint.c) $(CAN_SRC)
SIM_HDR     := $(wildcard sim/*.h) $(CAN_HDR)
SIM_LCMC    := $(addprefix gen/lcmtypes/c/,vf_arm_cmd_t.c vf_arm_status_t.c vf_image_t.c vf_sim_truth_t.c)
SIM_LCMDIR   = $(firstword $(wildcard $(VENV)/lib/python3*/site-packages/include/lcm))
SIM_LCMPFX   = $(patsubst %/include/lcm,%,$(SIM_LCMDIR))
SIM_CFLAGS  := -std=c11 -O2 -g -Wall -Wextra -Werror -D_XOPEN_SOURCE=700 \
               -DVF_MODEL_DIR='"$(CURDIR)/sim/models"'
SIM_LDLIBS  := -lmujoco -lz -ldl -lm $$(pkg-config --libs libsodium 2>/dev/null || echo -lsodium)

.PHONY: sim
sim: $(SIM_BIN) ## build the simulator (build/sim/vf-sim)

# Generated LCM code is compiled with the same flags; it depends on lcm-gen's output stamp.
$(SIM_BIN): $(SIM_SRC) $(SIM_HDR) $(LCMSTAMP) sim/rules.mk
	@mkdir -p $(@D)
	$(CC) $(SIM_CFLAGS) -Isim -Igen/lcmtypes/c -I$(SIM_LCMPFX)/include $$(pkg-config --cflags glib-2.0) \
	  -o $@.tmp $(SIM_SRC) $(SIM_LCMC) \
	  -L$(SIM_LCMPFX)/lib -Wl,-rpath,$(abspath $(SIM_LCMPFX)/lib) -llcm $$(pkg-config --libs glib-2.0) \
	  $(SIM_LDLIBS)
	mv -f $@.tmp $@  # a running vf-sim keeps its old file; none sees a half-written one

TEST_DEPS  += $(SIM_BIN)
BENCH_DEPS += $(SIM_BIN)
