# On a machine with only python3: `make test` and `make gallery` create .venv and install everything.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-cpsph
GALLERY_N ?= 11

.PHONY: test test-all gallery lint clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,mpi]' mpich  # mpich's wheel puts mpiexec in .venv/bin
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m ''

# every built-in case at a small size, its summary on stdout (the figures come with the gallery issue)
gallery: $(STAMP)
	@set -e; for c in $$($(BIN)/cpsph cases | cut -d' ' -f1); do \
		$(BIN)/cpsph run $$c --n $(GALLERY_N) --quiet || [ $$? -eq 3 ]; echo; done

lint: $(STAMP)
	$(BIN)/ruff check cpsph tests

# numba's on-disk cache does not track edits to inlined helpers in other modules: clear it after such edits
clean:
	find cpsph -name '*.nbi' -delete -o -name '*.nbc' -delete
