# runtime/target/: the executor on other processors (issue 16). Included by the Makefile; the
# per-target tools and flags are in runtime/target/<TARGET>.mk (runtime/rules.mk includes it).
#
#   make TARGET=aarch64 exec       build/aarch64/<task>/vf-exec (LCM and CAN), cross-built
#   make target-deps               install the cross toolchains, qemu, Frama-C (tools/target/install-deps)
#   make target-test               the runtime tests with aarch64 binaries under qemu-aarch64-static,
#                                  then tests/test_target.py (Cortex-M3/M4 under qemu-system-arm)
# docs/runtime.md has the sizes and speeds; docs/deploy.md how to install on an ARM robot computer.

TARGET_TESTS_AARCH64 := tests/test_runtime_step.py tests/test_runtime_trace.py tests/test_runtime_lcm.py

.PHONY: target-deps target-test target-test-aarch64

target-deps: ## install the target toolchains: aarch64 cross gcc + arm64 glib, arm-none-eabi, qemu, Frama-C
	tools/target/install-deps all

# The generated-code tests and the LCM netns test, their binaries cross-built and run under
# qemu-aarch64-static (tests/runtime_support.py: VF_TARGET). Part of `make test`.
target-test-aarch64: $(LCMSTAMP)
	@$(MAKE) -s --no-print-directory TARGET=aarch64 runtime-flags >/dev/null
	VF_TARGET=aarch64 $(PY) -m pytest -q $(PYTEST_PAR) $(TARGET_TESTS_AARCH64)

target-test: target-test-aarch64 ## runtime tests on aarch64 (qemu-user) and Cortex-M3/M4 bare metal (qemu-system-arm)
	$(PY) -m pytest -q tests/test_target.py

# tests/test_target.py runs with the rest of tests/ in `make test`.
TEST_DEPS += target-test-aarch64
