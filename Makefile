# circdiag — the two commands a fresh machine needs: `make demo`, `make test`.
BUILD  ?= build
PREFIX ?= /usr/local
DESTDIR ?=
JOBS   ?= 2

.PHONY: all deps build compile test test-asan fuzz demo bench install clean check-contract

all: build

deps:
	@scripts/install-deps

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_INSTALL_PREFIX=$(PREFIX)

build: deps
	$(MAKE) compile

# compile without looking for missing packages (make install uses it: a
# production controller is not changed by apt-get; `make deps` installs them)
compile: $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure --timeout 1500

# The whole suite (unit, fuzz regression, panel, end-to-end on LinuxCNC) built
# with AddressSanitizer + UndefinedBehaviorSanitizer in its own folder; any
# sanitizer report is fatal. Reports of processes HAL starts (circle_diag
# under LinuxCNC) land in $(ASAN_BUILD)/sanitizer-logs and fail the target too.
# docs/reliability.md.
ASAN_BUILD ?= build-asan
SAN_FLAGS = -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
SAN_LOGS = $(abspath $(ASAN_BUILD))/sanitizer-logs
# The soak (label soak) is left out: it measures the analyser's memory over
# many runs, which ASan's quarantine inflates; it runs in `make test`.
ASAN_CTEST_ARGS ?= -LE soak

$(ASAN_BUILD)/CMakeCache.txt:
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_INSTALL_PREFIX=$(PREFIX) \
	  -DCMAKE_C_FLAGS="$(SAN_FLAGS)" -DCMAKE_CXX_FLAGS="$(SAN_FLAGS)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(SAN_FLAGS)" -DCMAKE_SHARED_LINKER_FLAGS="$(SAN_FLAGS)"

test-asan: deps $(ASAN_BUILD)/CMakeCache.txt
	cmake --build $(ASAN_BUILD) -j$(JOBS)
	rm -rf $(SAN_LOGS) && mkdir -p $(SAN_LOGS) && chmod 1777 $(SAN_LOGS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=log_path=$(SAN_LOGS)/asan:detect_leaks=1 \
	  UBSAN_OPTIONS=log_path=$(SAN_LOGS)/ubsan:print_stacktrace=1:halt_on_error=1 \
	  ctest --output-on-failure --timeout 1500 $(ASAN_CTEST_ARGS); rc=$$?; \
	  if [ -n "$$(ls $(SAN_LOGS))" ]; then echo "sanitizer reports:"; cat $(SAN_LOGS)/*; exit 1; fi; exit $$rc

# libFuzzer targets (clang-14), each run FUZZ_SECONDS (FUZZ_TARGETS: some of
# trajectory effects models image compensate); scripts/fuzz.
FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_TARGETS="$(FUZZ_TARGETS)" scripts/fuzz build-fuzz

demo: build
	scripts/demo $(BUILD)

bench: build
	scripts/bench $(BUILD)

check-contract: build
	../shared/tools/check-contract $(BUILD)/cli/circdiag

# installs only: no apt-get (run `make deps` first on a machine without the
# build dependencies; a missing one stops cmake with its name)
install: compile
	DESTDIR=$(DESTDIR) cmake --install $(BUILD) --prefix $(PREFIX)

clean:
	rm -rf $(BUILD)
