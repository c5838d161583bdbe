# flexarm: every target sets itself up (a .venv made here), so any of them works first on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
FLEXARM := $(VENV)/bin/flexarm
STAMP  := $(VENV)/.installed
ARM    ?= arms/feng3.yaml
THESIS_ARMS := arms/feng3.yaml arms/feng2.yaml arms/feng2_sim.yaml
# redundant test arms (4 and 6 links) of the 4-6 link IK: tests, bench, embedded
CHAIN_ARMS := arms/chain4.yaml arms/chain6.yaml
# test arms with effects and terms (issue 20), closed-form and redundant: generated code with
# run-time inputs (temperature, a joint's history)
EFFECT_ARMS := arms/feng3_effects.yaml arms/chain4_effects.yaml

.PHONY: setup demo test derive derive-all check-drift bench prove embedded clean

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $(STAMP)

## The main job on the thesis arms: Tables X/XI, Fig. 16, the two-link experiment
## (STATICS=second-order: the plant's links as elastica and the second-order controller).
STATICS ?= linear
demo: $(STAMP)
	$(FLEXARM) demo --out build/demo --statics $(STATICS)

## The whole test suite (CI runs this through .ci/run), one worker per core (pytest-xdist);
## a file's tests stay on one worker, so a module's fixtures (a compiled library, the wheel) are
## built once. TEST_JOBS=0 runs it in this one process.
TEST_JOBS ?= auto
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile

## Derive one arm (ARM=arms/<name>.yaml) into generated/<name>/.
derive: $(STAMP)
	$(FLEXARM) derive $(ARM)

derive-all: $(STAMP)
	for a in $(THESIS_ARMS) $(CHAIN_ARMS) $(EFFECT_ARMS); do $(FLEXARM) derive $$a || exit 1; done

check-drift: $(STAMP)
	for a in $(THESIS_ARMS) $(CHAIN_ARMS) $(EFFECT_ARMS); do $(FLEXARM) derive $$a --check || exit 1; done

bench: $(STAMP)
	$(PY) bench/run.py --out build/bench.json

## The three proofs: concealed named effects, physics outside the vocabulary, and the closed loop
## (diagnose -> --improved -> derive -> the controller on the true plant); every table, even if one fails.
prove: $(STAMP)
	$(FLEXARM) prove; status=$$?; $(FLEXARM) prove --open-world || status=1; $(FLEXARM) prove --closed-loop || exit 1; exit $$status

## Cortex-M4F and ARM Linux cross builds (qemu vs host), sanitizers, a bounded fuzz run.
EMBEDDED_FLAGS ?=
embedded: $(STAMP)
	$(PY) embedded/build.py --out build/embedded $(EMBEDDED_FLAGS)

clean:
	rm -rf build
