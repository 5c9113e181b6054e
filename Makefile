# tenscli: set-up, the pipeline on a structure, tests and benchmarks.
#   make example                 # venv + pipeline on structures/thesis2d.yaml into build/thesis2d/
#   make example STRUCTURE=structures/prism3d.yaml
#   make example STRUCTURE=structures/tower3d.yaml PLAN=structures/plans/tower3d_bend.yaml
#   make test                    # venv + test suite
#   make bench                   # venv + benchmarks (prints figures, asserts nothing)
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
STRUCTURE ?= structures/thesis2d.yaml
# A separate plan file; empty: the structure file's own plan section, if it has one.
PLAN ?=
BUILD ?= build
NAME := $(basename $(notdir $(STRUCTURE)))
OUT := $(BUILD)/$(NAME)
PYTEST_ARGS ?=

.DELETE_ON_ERROR:
.PHONY: example test bench venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $@

HAS_PLAN := $(or $(PLAN),$(shell grep -qs '^plan:' $(STRUCTURE) && echo yes))
example: $(OUT)/statics.h5 $(if $(HAS_PLAN),$(OUT)/plan.h5 $(OUT)/sim_feedforward.h5)

$(OUT)/statics.h5: $(STRUCTURE) $(STAMP)
	@mkdir -p $(@D)
	$(BIN)/tenscli statics $(STRUCTURE) -o $@ > $(OUT)/statics.txt
	@cat $(OUT)/statics.txt

$(OUT)/plan.h5: $(STRUCTURE) $(PLAN) $(STAMP)
	@mkdir -p $(@D)
	$(BIN)/tenscli plan $(STRUCTURE) $(PLAN) -o $@ > $(OUT)/plan.txt
	@cat $(OUT)/plan.txt

$(OUT)/sim_feedforward.h5: $(OUT)/plan.h5
	$(BIN)/tenscli simulate $< -o $@ > $(OUT)/sim_feedforward.txt
	@cat $(OUT)/sim_feedforward.txt

test: $(STAMP)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(BUILD)
