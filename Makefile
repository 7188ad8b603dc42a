# therblig: the two commands a new user types are `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO_OUT ?= artefacts/demo

.PHONY: install demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,draw,bench,cluster]'
	touch $(STAMP)

install: $(STAMP)

# The main job: a demonstration seen by the camera becomes the UR3's program (issue 5).
demo: $(STAMP)
	$(VENV)/bin/therblig demo cube-stacking --order red,blue,green --seed 4 --out $(DEMO_OUT)

# The suite on every core (pytest-xdist; worksteal evens out the few long end-to-end tests).
# One process: $(PY) -m pytest -q -p no:xdist
test: $(STAMP)
	$(PY) -m pytest -q -n auto --dist worksteal

# hand-images takes about 16 minutes: make bench BENCHMARKS=hand-images
BENCHMARKS ?= motion stacking hals imu

bench: $(STAMP)
	@for b in $(BENCHMARKS); do echo "== therblig bench $$b"; $(VENV)/bin/therblig bench $$b || exit 1; done

clean:
	rm -rf $(VENV) artefacts .pytest_cache
