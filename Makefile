# sakuga_render: `make preview` renders the sample, `make test` runs the tests.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT := out/preview

.PHONY: install preview test golden-update lint bench clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $(STAMP)

preview: $(STAMP)
	$(BIN)/sakuga-render render rigs/hana/wave.shot.json --smooth --out $(OUT)/smooth
	$(BIN)/sakuga-render render rigs/hana/wave.shot.json --out $(OUT)/sakuga
	$(BIN)/sakuga-render plan rigs/hana/wave.shot.json -o $(OUT)/wave.plan.json
	$(BIN)/sakuga-render plan rigs/hana/wave.shot.json --format csv -o $(OUT)/wave.plan.csv
	@echo "preview written to $(OUT)/: smooth/ and sakuga/ (PNG + EXR sequences), wave.plan.json, wave.plan.csv"

test: $(STAMP)
	$(BIN)/python -m pytest -q

golden-update: $(STAMP)
	$(BIN)/python -m pytest -q tests/test_golden.py --golden-update

bench: $(STAMP)
	$(BIN)/python bench/bench.py
	@echo "results: bench/results.md"

lint: $(STAMP)
	$(BIN)/ruff check sakuga_render tests

clean:
	rm -rf out $(VENV)
