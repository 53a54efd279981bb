# On a machine with only python3: `make test` and `make gallery` create .venv and install everything.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-cpsph
# the notebooks' size: tiny | quick (the committed gallery) | paper
SIZE ?= quick
# Tables 2-3: the lattice sizes of `cpsph scaling` per size (paper: the paper's)
SCALING_N_tiny := 21
SCALING_N_quick := 41,61
SCALING_N_paper := 61,81,101
SCALING_RANKS ?= 1,2
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]_*.py))
# off-screen rendering (pyvista): Mesa's EGL, installed when missing on Debian/Ubuntu (we may be root)
SYSTEM_LIBS := libegl1 libgl1-mesa-dri
# the browser tests (tests/test_browser.py, marker `browser`): Debian's Chromium and its WebDriver
BROWSER_PKGS := chromium chromium-driver
# make test-all: pvpython (tests/test_paraview.py); Debian's ParaView renders through X only, hence xvfb-run
PARAVIEW_PKGS := paraview xvfb xauth
# the Debian packages $(1) when dpkg says any is missing, as root or through sudo; a failure leaves the
# tests that need them skipping, it does not stop the target
define apt_optional
	@if command -v dpkg >/dev/null && command -v apt-get >/dev/null && ! dpkg -s $(1) >/dev/null 2>&1; then \
		echo "installing $(1) ($(2))"; \
		{ $$( [ "$$(id -u)" = 0 ] || echo sudo ) apt-get update -qq || true; } && \
		$$( [ "$$(id -u)" = 0 ] || echo sudo ) apt-get install -y -qq $(1) \
		|| echo "could not install $(1): $(2) will skip"; fi
endef

.PHONY: test test-all gallery notebooks lab system-libs system-browser system-paraview lint clean

system-libs:
	@if command -v dpkg >/dev/null && ! dpkg -s $(SYSTEM_LIBS) >/dev/null 2>&1; then \
		echo "installing $(SYSTEM_LIBS) (off-screen rendering)"; \
		{ $$( [ "$$(id -u)" = 0 ] || echo sudo ) apt-get update -qq || true; } && \
		$$( [ "$$(id -u)" = 0 ] || echo sudo ) apt-get install -y -qq $(SYSTEM_LIBS); fi

system-browser:
	$(call apt_optional,$(BROWSER_PKGS),the browser tests)

system-paraview:
	$(call apt_optional,$(PARAVIEW_PKGS),the ParaView tests)

$(STAMP): pyproject.toml | system-libs
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,mpi,viz,geometry,notebooks,compare]' mpich  # mpich's wheel puts mpiexec in .venv/bin
	$(BIN)/python -m ipykernel install --sys-prefix --name python3  # "python3" resolves to the venv's python
	touch $(STAMP)

# the tests run on TEST_WORKERS processes (pytest-xdist), each test file whole on one of them (its module
# fixtures built once); TEST_WORKERS=0 runs them in this process, one after another
TEST_WORKERS ?= 2
XDIST = $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

test: $(STAMP) | system-browser
	$(BIN)/python -m pytest -q $(XDIST) --durations=25  # the slowest 25 in the log: what to move under `slow`

test-all: $(STAMP) | system-browser system-paraview
	$(BIN)/python -m pytest -q $(XDIST) -m ''

# every notebook off-screen at $(SIZE): gallery/fig01.png ... fig14.png, table1-3.md, README.md
# (runs are cached in $$CPSPH_CACHE, default ~/.cache/cpsph: a second `make gallery` only redraws)
gallery: $(STAMP)
	@set -e; start=$$(date +%s); mkdir -p gallery; \
	CPSPH_SIZE=$(SIZE) CPSPH_GALLERY=$(CURDIR)/gallery $(BIN)/python -m cpsph.viz.notebook $(NOTEBOOKS) --out build/notebooks \
		--timeout $(if $(filter paper,$(SIZE)),86400,900); \
	echo "cpsph scaling --n $(SCALING_N_$(SIZE)) --ranks $(SCALING_RANKS)"; \
	PATH=$(CURDIR)/$(BIN):$$PATH $(BIN)/cpsph scaling --n $(SCALING_N_$(SIZE)) --ranks $(SCALING_RANKS) --steps 5 --json > gallery/scaling.json; \
	$(BIN)/python -m cpsph.viz.gallery gallery --scaling gallery/scaling.json \
		--command "make gallery$(if $(filter-out quick,$(SIZE)), SIZE=$(SIZE))" \
		--minutes $$(( ($$(date +%s) - start + 30) / 60 )); \
	echo "make gallery: $$(( $$(date +%s) - start )) s"

# the paired .ipynb files from the # %% scripts (outputs stripped); edit the .py, then run this
notebooks: $(STAMP)
	$(BIN)/jupytext --sync $(NOTEBOOKS)

# JupyterLab on notebooks/, on this machine only (127.0.0.1), no browser opened: open the URL it prints
# (with its token); explore(result) in a cell gives the live 3-D view (docs/exploring.md). cpsph.viz.lab
# keeps the repository clean: figures go to ~/.cache/cpsph/figures (not gallery/), and a tracked notebook is
# saved without its outputs. As root (a container) it adds --allow-root, which JupyterLab wants.
LAB_PORT ?= 8888
lab: $(STAMP)
	$(BIN)/python -m cpsph.viz.lab --port=$(LAB_PORT) --root=$(CURDIR)/notebooks

lint: $(STAMP)
	$(BIN)/ruff check cpsph tests notebooks

# numba's on-disk cache does not track edits to inlined helpers in other modules: clear it after such edits
clean:
	find cpsph -name '*.nbi' -delete -o -name '*.nbc' -delete
