# circdiag — the two commands a fresh machine needs: `make demo`, `make test`.
BUILD  ?= build
PREFIX ?= /usr/local
DESTDIR ?=
JOBS   ?= 2

.PHONY: all deps build test demo bench install clean check-contract

all: build

deps:
	@scripts/install-deps

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_INSTALL_PREFIX=$(PREFIX)

build: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure --timeout 1500

demo: build
	scripts/demo $(BUILD)

bench: build
	scripts/bench $(BUILD)

check-contract: build
	../shared/tools/check-contract $(BUILD)/cli/circdiag

install: build
	DESTDIR=$(DESTDIR) cmake --install $(BUILD) --prefix $(PREFIX)

clean:
	rm -rf $(BUILD)
