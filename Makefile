# circdiag — the two commands a fresh machine needs: `make demo`, `make test`.
BUILD  ?= build
PREFIX ?= /usr/local
DESTDIR ?=
JOBS   ?= 2

.PHONY: all deps build test test-asan fuzz demo bench install deb clean check-contract docs-effects lathe-hal

all: build

deps:
	@scripts/install-deps

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_INSTALL_PREFIX=$(PREFIX)

build: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j$(JOBS)

# CTEST_JOBS: the tests without LinuxCNC run beside one another; every test
# that starts HAL or a GUI is RUN_SERIAL (one HAL per machine, and nothing
# else beside it to disturb its thread), so it runs alone whatever -j says.
CTEST_JOBS ?= 2
test: build
	cd $(BUILD) && ctest --output-on-failure --timeout 1500 -j$(CTEST_JOBS)

# The whole suite (unit, fuzz regression, panel, end-to-end on LinuxCNC) built
# with AddressSanitizer + UndefinedBehaviorSanitizer in its own folder; any
# sanitizer report is fatal. Reports of processes HAL starts (circle_diag
# under LinuxCNC) land in $(ASAN_BUILD)/sanitizer-logs and fail the target too.
# docs/reliability.md.
ASAN_BUILD ?= build-asan
SAN_FLAGS = -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
SAN_LOGS = $(abspath $(ASAN_BUILD))/sanitizer-logs
# The soak (label soak) is left out: it measures the analyser's memory over
# many runs, which ASan's quarantine inflates; it runs in `make test`. So are
# the machine kinds (label machines: inch, TWOPASS, stepper, gantry, about
# 5.5 min) and the real AXIS (label gui, about 1 min), to keep .ci/run under
# an hour, the Debian package (label deb: it would package the sanitizer
# build) and the effect drill (label drill: it builds a scratch tree of its
# own, without the sanitizers), and the long e2e repeats of a path another
# case covers (label long: five compensation cases and bad_config_hal,
# about 4.5 min; tests/e2e/CMakeLists.txt); all run in `make test`, and
# `make test-asan ASAN_CTEST_ARGS=` runs everything.
ASAN_CTEST_ARGS ?= -LE "soak|machines|gui|deb|drill|long"

$(ASAN_BUILD)/CMakeCache.txt:
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_INSTALL_PREFIX=$(PREFIX) \
	  -DCMAKE_C_FLAGS="$(SAN_FLAGS)" -DCMAKE_CXX_FLAGS="$(SAN_FLAGS)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(SAN_FLAGS)" -DCMAKE_SHARED_LINKER_FLAGS="$(SAN_FLAGS)"

test-asan: deps $(ASAN_BUILD)/CMakeCache.txt
	cmake --build $(ASAN_BUILD) -j$(JOBS)
	rm -rf $(SAN_LOGS) && mkdir -p $(SAN_LOGS) && chmod 1777 $(SAN_LOGS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=log_path=$(SAN_LOGS)/asan:detect_leaks=1 \
	  UBSAN_OPTIONS=log_path=$(SAN_LOGS)/ubsan:print_stacktrace=1:halt_on_error=1 \
	  ctest --output-on-failure --timeout 1500 -j$(CTEST_JOBS) $(ASAN_CTEST_ARGS); rc=$$?; \
	  if [ -n "$$(ls $(SAN_LOGS))" ]; then echo "sanitizer reports:"; cat $(SAN_LOGS)/*; exit 1; fi; exit $$rc

# libFuzzer targets (clang-14), each run FUZZ_SECONDS (FUZZ_TARGETS: some of
# trajectory effects models image compensate); scripts/fuzz.
FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_TARGETS="$(FUZZ_TARGETS)" scripts/fuzz build-fuzz

demo: build
	scripts/demo $(BUILD)

# The effect table of docs/hal-reference.md from the catalogue (algo/effects/).
lathe-hal:
	scripts/lathe-hal

docs-effects: build
	cmake --build $(BUILD) --target docs-effects

bench: build
	scripts/bench $(BUILD)

check-contract: build
	../shared/tools/check-contract $(BUILD)/cli/circdiag

# Installing on a controller installs, it never runs apt-get (that is `make
# deps`): a production machine may be offline, or run LinuxCNC from
# linuxcnc.org or a run-in-place build that Debian's packages would clash with.
# It builds what is not built yet; a missing library is CMake's error, with
# `make deps` as the cure.
install: $(BUILD)/CMakeCache.txt
	@cmake --build $(BUILD) -j$(JOBS) || { echo "make install: the build failed; 'make deps' installs the Debian packages it needs (as root)" >&2; exit 1; }
	DESTDIR=$(DESTDIR) cmake --install $(BUILD) --prefix $(PREFIX)

# The Debian package circdiag_<version>_amd64.deb in $(BUILD) (CPack's DEB
# generator; packaging/CMakeLists.txt), then lintian on it when installed.
# Install with `sudo apt install ./$(BUILD)/circdiag_*_amd64.deb`.
deb: build
	cd $(BUILD) && cpack -G DEB
	@if command -v lintian >/dev/null; then lintian $(BUILD)/circdiag_*_amd64.deb; fi

clean:
	rm -rf $(BUILD)
