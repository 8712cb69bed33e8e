# MicroPattern — developer entry points.  Works from any directory:
#   make -C /path/to/repo test      make -f /path/to/repo/Makefile run
#
# Only Debian's /usr/bin/python3 can import FreeCAD; the python3 first on PATH
# may be another build, so it is never used here.

ROOT := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))

PYTHON     ?= /usr/bin/python3
FREECADCMD ?= freecadcmd
PYTEST_ARGS ?= -q

# Where FreeCAD 0.20.2 on Debian reads user addons (checked with freecadcmd):
# $FREECAD_USER_HOME/Mod if that variable is set, else
# ${XDG_DATA_HOME:-$HOME/.local/share}/FreeCAD/Mod.  The old ~/.FreeCAD/Mod is
# NOT read by 0.20.2 (it only prints "User path has changed ...").
FREECAD_USER_MODS ?= $(if $(FREECAD_USER_HOME),$(FREECAD_USER_HOME)/Mod,$(or $(XDG_DATA_HOME),$(HOME)/.local/share)/FreeCAD/Mod)
FREECAD_MOD ?= $(FREECAD_USER_MODS)/MicroPattern

.PHONY: all deps lint run test test-debian12 test-debian13 debian13-root bench samples screenshots install uninstall clean

all: test

deps:
	@bash "$(ROOT)/tools/ensure_deps.sh"

RUFF ?= $(or $(MICROPATTERN_RUFF_DIR),/var/cache/micropattern/ruff-0.17.7)/bin/ruff

# ruff, configured in pyproject.toml (line length 100, as FreeCAD's own sources).
lint: deps
	cd "$(ROOT)" && $(RUFF) check --no-cache .

run: deps
	cd "$(ROOT)" && $(PYTHON) tools/run_samples.py

# pytest's cache would write .pytest_cache into the checkout; keep it clean.
# FreeCAD's own suites run from tests/test_freecad_suites.py (each with a timeout):
#   FREECAD_USER_HOME=<tmp with Mod/MicroPattern -> repo> freecadcmd -t TestMicroPattern
#   ... QTWEBENGINE_DISABLE_SANDBOX=1 xvfb-run -a freecad -t TestMicroPatternGui
# make test runs the whole suite twice: on this machine's FreeCAD 0.20.2 (Debian 12) and on
# FreeCAD 1.0 (Debian 13) in a root made by tools/debian13_root.sh (built once, then cached
# in $(DEBIAN13_ROOT)); it fails if either run fails.
DEBIAN13_ROOT ?= $(or $(MICROPATTERN_TRIXIE_ROOT),/var/cache/micropattern/trixie)
SUITE = PYTHONDONTWRITEBYTECODE=1 /usr/bin/python3 -m pytest $(PYTEST_ARGS) -p no:cacheprovider tests

# The two runs go at the same time (one after the other took 27 min on 2 cores; most of a
# run is one busy core): the 1.0 run's output is kept in a file and printed when both are
# done.  They share only the checkout, where nothing but numba's caches is written (one
# file per Python version).  Ctrl-C, or a TERM to make's process group, stops both (the
# root's script passes TERM on to its suite; checked: no process left behind).
test: deps lint debian13-root
	@log=$$(mktemp); rc=0; cd "$(ROOT)"; \
	$(DEBIAN13_SUITE) > "$$log" 2>&1 & pid=$$!; \
	trap 'kill -TERM $$pid 2>/dev/null; wait $$pid; rm -f "$$log"; exit 130' INT TERM; \
	$(MAKE) --no-print-directory -f "$(ROOT)/Makefile" test-debian12 || rc=1; \
	echo "== the suite on FreeCAD 1.0 (Debian 13 root $(DEBIAN13_ROOT)), run at the same time =="; \
	wait $$pid || rc=1; cat "$$log"; rm -f "$$log"; \
	if [ $$rc -ne 0 ]; then echo "make test: the suite failed on FreeCAD 0.20.2 or 1.0 (see above)" >&2; fi; \
	exit $$rc

# The suite on this machine's FreeCAD (0.20.2 on Debian 12).
test-debian12: deps
	@echo "== the suite on this machine's FreeCAD (Debian 12) =="
	cd "$(ROOT)" && $(SUITE)

# The suite on FreeCAD 1.0 (Debian 13), inside the cached Debian 13 root (DEBIAN13_SUITE is
# run from $(ROOT): the script's path is relative).
DEBIAN13_SUITE = bash tools/debian13_root.sh --root "$(DEBIAN13_ROOT)" run --private-tmp \
    --env "CI=$${CI:-}" -- /bin/sh -c 'cd "$$0" && $(SUITE)' "$(ROOT)"

test-debian13: debian13-root
	@echo "== the suite on FreeCAD 1.0 (Debian 13 root $(DEBIAN13_ROOT)) =="
	cd "$(ROOT)" && $(DEBIAN13_SUITE)

debian13-root:
	@bash "$(ROOT)/tools/debian13_root.sh" --root "$(DEBIAN13_ROOT)" ensure

# The README's pictures, taken by the GUI suite (a plain make test leaves docs/ alone).
screenshots: deps
	cd "$(ROOT)" && PYTHONDONTWRITEBYTECODE=1 MICROPATTERN_SCREENSHOT="$(ROOT)/docs/images/workbench.png" \
	$(PYTHON) -m pytest $(PYTEST_ARGS) -p no:cacheprovider tests/test_freecad_suites.py -k gui

bench: deps
	@cd "$(ROOT)" && test -f tools/bench.py || \
	    { echo "make bench: tools/bench.py does not exist yet" >&2; exit 1; }
	cd "$(ROOT)" && $(PYTHON) tools/bench.py

samples: deps
	cd "$(ROOT)" && $(FREECADCMD) tools/make_samples.py

install:
	@if [ -e "$(FREECAD_MOD)" ] && [ ! -L "$(FREECAD_MOD)" ]; then \
	    echo "make install: $(FREECAD_MOD) exists and is not a symlink; remove it first" >&2; \
	    exit 1; fi
	mkdir -p "$(dir $(FREECAD_MOD))"
	ln -sfn "$(ROOT)" "$(FREECAD_MOD)"
	@echo "MicroPattern linked: $(FREECAD_MOD) -> $(ROOT)"

uninstall:
	@if [ -L "$(FREECAD_MOD)" ]; then rm -f "$(FREECAD_MOD)"; \
	    echo "removed $(FREECAD_MOD)"; \
	elif [ -e "$(FREECAD_MOD)" ]; then \
	    echo "make uninstall: $(FREECAD_MOD) is not a symlink; left alone" >&2; exit 1; \
	else echo "nothing to remove at $(FREECAD_MOD)"; fi

clean:
	rm -rf "$(ROOT)/build" "$(ROOT)/.pytest_cache"
	find "$(ROOT)" -path "$(ROOT)/.git" -prune -o -type d -name __pycache__ -prune -exec rm -rf {} +
