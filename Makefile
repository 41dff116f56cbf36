# Convenience targets. `make demo` and `make test` are the README quick start.
BUILD     ?= build
PRESET    ?= default
VENV      := .venv
SUDO      := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
JOBS      ?= $(shell nproc)

APT_PACKAGES := build-essential cmake ninja-build pkg-config git \
  libeigen3-dev catch2 libcli11-dev libtomlplusplus-dev zlib1g-dev \
  libbenchmark-dev python3 python3-venv rt-tests

.PHONY: deps build test demo clean install cross-deps cross-test cross-test-aarch64 cross-test-armhf \
  bench bench-deps fuzz fuzz-long fuzz-deps sanitize sanitize-thread soak soak-deps

# Installs the Debian packages of $(2) that are missing (idempotent; dpkg-query,
# not dpkg -s: with the cross architectures added, `dpkg -s zlib1g-dev` fails as
# ambiguous (amd64 and arm64 instances) although it is installed). $(1) names the step.
define apt_install
	@missing=$$(for p in $(2); do \
	  dpkg-query -W -f='$${db:Status-Abbrev}\n' $$p 2>/dev/null | grep -q '^ii' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "$(1): installing$$(echo $$missing | sed 's/^/ /')"; \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $$missing; \
	fi
endef

deps: $(VENV)/.stamp
	$(call apt_install,deps,$(APT_PACKAGES))

# The virtual environment depends on the apt step (python3-venv) and the pins.
$(VENV)/.stamp: tools/requirements.txt
	$(call apt_install,venv,python3 python3-venv)
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r tools/requirements.txt
	touch $@

build: deps
	cmake --preset $(PRESET)
	cmake --build --preset $(PRESET) -j $(JOBS)

test: build
	ctest --preset $(PRESET) -j $(JOBS)

demo: build
	./tools/demo.sh $(BUILD)

clean:
	rm -rf $(BUILD)

# Installs the programs, the default configuration, the systemd unit and the
# libraries (a CMake package) of a build: `make install BUILD=build-aarch64
# DESTDIR=/tmp/stage` stages a cross build for the payload computer.
PREFIX ?= /usr/local
install:
	DESTDIR=$(DESTDIR) cmake --install $(BUILD) --prefix $(PREFIX)

# --- embedded: cross builds under qemu, benchmarks, fuzzing, sanitizers
CROSS_PACKAGES := g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user qemu-user-binfmt \
  zlib1g-dev:arm64 libtomlplusplus-dev:arm64 libc6:arm64 libstdc++6:arm64 \
  zlib1g-dev:armhf libtomlplusplus-dev:armhf libc6:armhf libstdc++6:armhf
FUZZ_PACKAGES  := clang-14 libclang-rt-14-dev
# libpcl-dev: the optional PCL baseline (slant-bench-pcl), large (~420 packages).
BENCH_PACKAGES := valgrind libpcl-dev

# The target architectures are added to dpkg first.
cross-deps: deps
	@for a in arm64 armhf; do \
	  dpkg --print-foreign-architectures | grep -qx $$a || $(SUDO) dpkg --add-architecture $$a; \
	done
	$(call apt_install,cross-deps,$(CROSS_PACKAGES))
	$(SUDO) ./cmake/toolchains/qemu-binfmt.sh aarch64 arm

# Cross-builds everything and runs the whole ctest suite on the ARM binaries
# under qemu-user (build-aarch64/, build-armhf/).
# Tests listed in cmake/toolchains/emulation-known-failures.txt are left out, loudly.
# Real-time tests run ~5-10x slower under qemu on a shared machine: a failed test
# is run again (up to 3 times in all) before it counts as failed.
CROSS_KNOWN_FAILURES := cmake/toolchains/emulation-known-failures.txt
CROSS_CTEST_ARGS ?= --repeat until-pass:3
cross-test: cross-test-aarch64 cross-test-armhf
cross-test-aarch64 cross-test-armhf: cross-test-%: cross-deps
	cmake --preset $*
	cmake --build --preset $* -j $(JOBS)
	@names=$$(sed -e 's/#.*//' -e 's/[[:space:]]*$$//' $(CROSS_KNOWN_FAILURES) | grep -v '^$$' || true); \
	if [ -n "$$names" ]; then \
	  echo "cross-test-$*: NOT RUN (known failures outside the emulation, $(CROSS_KNOWN_FAILURES)):"; \
	  grep -v '^#' $(CROSS_KNOWN_FAILURES) | grep -v '^[[:space:]]*$$' | sed 's/^/  /'; \
	  ctest --preset $* -j $(JOBS) $(CROSS_CTEST_ARGS) -E "^($$(echo $$names | tr ' ' '|'))$$"; \
	else \
	  ctest --preset $* -j $(JOBS) $(CROSS_CTEST_ARGS); \
	fi

# Benchmarks on the host build, instruction counts under callgrind, the PCL
# baseline, one table. Its packages first, so that the build finds PCL.
bench-deps: deps
	$(call apt_install,bench-deps,$(BENCH_PACKAGES))
bench: bench-deps
	$(MAKE) build
	./bench/run.sh $(BUILD)

# libFuzzer targets (clang, ASan + UBSan) in build-fuzz/, each given a short smoke run.
fuzz-deps: deps
	$(call apt_install,fuzz-deps,$(FUZZ_PACKAGES))
fuzz: fuzz-deps
	cmake --preset fuzz
	cmake --build --preset fuzz -j $(JOBS) --target fuzz_all
	./fuzz/smoke.sh build-fuzz
# Every target for FUZZ_LONG_RUNS (1e7) executions or FUZZ_LONG_SECONDS (7200),
# whichever comes first, one at a time; what they find that covers more is
# merged into fuzz/corpus/<target>/; prints a table (fuzz/long.sh).
fuzz-long: fuzz-deps
	cmake --preset fuzz
	cmake --build --preset fuzz -j $(JOBS) --target fuzz_all
	./fuzz/long.sh build-fuzz

# The whole ctest suite under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/),
# and under ThreadSanitizer (build-tsan/).
sanitize: deps
	cmake --preset asan
	cmake --build --preset asan -j $(JOBS)
	ctest --preset asan -j $(JOBS)
sanitize-thread: deps
	cmake --preset tsan
	cmake --build --preset tsan -j $(JOBS)
	ctest --preset tsan -j $(JOBS)
# --- end embedded

# Soak: slantd --sim for SOAK_SECONDS (600) with every emulator fault cycling, the
# cores loaded (stress-ng) and cyclictest beside it; prints a table (tools/soak/run.py).
SOAK_PACKAGES := stress-ng rt-tests
soak-deps: deps
	$(call apt_install,soak-deps,$(SOAK_PACKAGES))
soak: soak-deps
	cmake --build $(BUILD) --target slantd slant-emulator -j $(JOBS)
	$(VENV)/bin/python tools/soak/run.py --bin $(BUILD)/bin

# The evaluation against the paper, both modes -> docs/evaluation/ (tools/eval/run.py --help).
.PHONY: eval
eval: build
	$(VENV)/bin/python tools/eval/run.py --build $(BUILD) --out docs/evaluation

# The fault matrix (tools/faults/run_matrix.py): every fault against the real
# emulator and daemon, measured -> docs/faults/matrix.md (about 5 minutes).
.PHONY: faults
faults: build
	$(VENV)/bin/python tools/faults/run_matrix.py --bin $(BUILD)/bin --out docs/faults

# The closed loop with ArduPilot SITL, by hand (tools/sitl/README.md):
#   make sitl-check SITL=PATH/arducopter [RUNS=20]
#   make sitl-slope SITL=PATH/arducopter [RUNS=5]   (surface tracking up a 5 deg slope)
.PHONY: sitl-check sitl-slope
RUNS ?= 20
sitl-slope: SITL_ARGS = --slope-deg 5
sitl-slope: sitl-check
sitl-check:
	@[ -n "$(SITL)" ] || { echo "sitl-check: give SITL=PATH/arducopter (an ArduCopter SITL binary)"; exit 2; }
	cmake --build $(BUILD) --target slantd slant-emulator slant_mavlink_python -j $(JOBS)
	$(VENV)/bin/python tools/sitl/sitl_check.py --sitl $(SITL) --bin $(BUILD)/bin \
	  --dialect $(BUILD)/mavlink-py --runs $(RUNS) $(SITL_ARGS)
