# vservo: the two commands of the README are `make demo` and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
STAMP := $(VENV)/.installed

.PHONY: demo test unit integration lint schema clean up

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/vservo demo

up: $(STAMP)
	$(BIN)/vservo up

# The unit tests in two processes (they are in-process and independent: 170 s -> 75 s on
# 2 cores), then the integration tests one at a time (real processes that must not starve).
test: $(STAMP)
	@rc=0; $(BIN)/python -m pytest -q -rs -n 2 tests/unit || rc=$$?; \
	$(BIN)/python -m pytest -q -rs tests/integration || rc=$$?; exit $$rc

unit: $(STAMP)
	$(BIN)/python -m pytest -q tests/unit

integration: $(STAMP)
	$(BIN)/python -m pytest -q -rs tests/integration

lint: $(STAMP)
	$(BIN)/ruff check protocol sim_robot services vservo tests
	$(BIN)/mypy protocol sim_robot services vservo

schema: $(STAMP)
	$(BIN)/python -m protocol.schema > docs/protocol.md

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
