# sakuga_render: `make preview` renders the sample, `make test` runs the tests.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT := out/preview

.PHONY: install preview test test-fast golden-update lint bench spine-reference spine-conformance spine-pixels clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[movie,farm,test]'
	touch $(STAMP)

SHOT := rigs/hana/wave.shot.json
TALK := rigs/hana/talk.shot.json
PAN := rigs/hana/pan.shot.json
LOOK := rigs/hana/look.shot.json

preview: $(STAMP)
	$(BIN)/sakuga-render render $(SHOT) --smooth --out $(OUT)/smooth
	$(BIN)/sakuga-render render $(SHOT) --out $(OUT)/sakuga
	$(BIN)/sakuga-render plan $(SHOT) -o $(OUT)/wave.plan.json
	$(BIN)/sakuga-render plan $(SHOT) --format csv -o $(OUT)/wave.plan.csv
	$(BIN)/sakuga-render graphs $(SHOT) -o $(OUT)/graphs --arc
	$(BIN)/sakuga-render review $(SHOT) -o $(OUT)/review
	$(BIN)/sakuga-render sheet $(SHOT) -o $(OUT)/wave.sheet.png
	$(BIN)/sakuga-render sheet $(SHOT) --crop face -o $(OUT)/wave.sheet-face.png
	$(BIN)/sakuga-render movie $(SHOT) -o $(OUT)/wave.preview.mp4
	$(BIN)/sakuga-render timesheet $(SHOT) -o $(OUT)/wave.xdts
	$(BIN)/sakuga-render timesheet $(SHOT) --format csv -o $(OUT)/wave.exposure.csv
	$(BIN)/sakuga-render plan $(TALK) -o $(OUT)/talk.plan.json
	$(BIN)/sakuga-render graphs $(TALK) -o $(OUT)/graphs
	$(BIN)/sakuga-render movie $(TALK) -o $(OUT)/talk.preview.mp4
	$(BIN)/sakuga-render render $(PAN) --format png --scale 0.5 --out $(OUT)/pan
	$(BIN)/sakuga-render plan $(PAN) -o $(OUT)/pan.plan.json
	$(BIN)/sakuga-render graphs $(PAN) -o $(OUT)/graphs
	$(BIN)/sakuga-render movie $(PAN) -o $(OUT)/pan.preview.mp4
	$(BIN)/sakuga-render timesheet $(PAN) --no-levels -o $(OUT)/pan/pan.xdts
	$(BIN)/sakuga-render render $(LOOK) --format png --scale 0.5 --out $(OUT)/look
	$(BIN)/sakuga-render plan $(LOOK) -o $(OUT)/look.plan.json
	$(BIN)/sakuga-render graphs $(LOOK) -o $(OUT)/graphs
	$(BIN)/sakuga-render sheet $(LOOK) --frames 18-65 --crop face -o $(OUT)/look.sheet-face.png
	$(BIN)/sakuga-render movie $(LOOK) -o $(OUT)/look.preview.mp4
	$(BIN)/sakuga-render timesheet $(LOOK) --no-levels -o $(OUT)/look/look.xdts
	@echo
	@echo "preview written to $(OUT)/:"
	@echo "  smooth/wave.####.png|exr   the original motion (PNG + OpenEXR sequences)"
	@echo "  sakuga/wave.####.png|exr   the sakuga version"
	@echo "  review/index.html          the review page: open it in a browser"
	@echo "  wave.preview.mp4           side by side, smooth | sakuga, with burn-in"
	@echo "  graphs/wave_*.png          motion graphs (smooth curves vs sakuga steps)"
	@echo "  wave.sheet.png, wave.sheet-face.png   contact sheets"
	@echo "  wave.plan.json|csv         the timing plan;  wave.xdts, wave.exposure.csv   timesheets"
	@echo "  body/, mouth/, eyes/       wave.xdts's drawing levels: import wave.xdts in OpenToonz"
	@echo "  talk.preview.mp4           the mouth driven by rigs/hana/dialogue.wav, with sound"
	@echo "  talk.plan.json, graphs/talk_mouth.png   its plan and mouth graph (audio envelope)"
	@echo "  pan/pan.####.png, pan.preview.mp4   a camera pan over a background: camera on 1s,"
	@echo "                             body on 3s, hair and ribbon on 2s (pan.plan.json, pan/pan.xdts)"
	@echo "  look/look.####.png, look.preview.mp4   face acting: she looks off (a dart), looks back"
	@echo "                             with a blink on the head turn, raises her brows and says"
	@echo "                             \"ほら、あっちを見て！ねえーっ！\" (the mouth on its vowel drawings,"
	@echo "                             the shout held open and shaking on 1s; look.plan.json,"
	@echo "                             look.sheet-face.png, graphs/look_*.png, look/look.xdts)"

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

golden-update: $(STAMP)
	$(BIN)/python -m pytest -q tests/test_golden.py --golden-update

bench: $(STAMP)
	$(BIN)/python bench/bench.py
	@echo "results: bench/results.md"

# Reference world transforms from the official Spine runtimes (needs Node.js and npm; not run in CI)
spine-reference: $(STAMP)
	$(BIN)/python tests/spine/make_fixtures.py
	cd tools/spine_reference && npm ci && node reference.mjs

# Every official example skeleton against spine-core 4.2.119 (bones and vertices, physics
# played from frame 0); EXAMPLES is the spine-runtimes examples/ folder (not run in CI).
# CONFORMANCE_ARGS: e.g. --skin NAME, --only STEM, --exports 3 (play our sakuga exports)
EXAMPLES ?= examples
CONFORMANCE_ARGS ?=
spine-conformance: $(STAMP)
	cd tools/spine_reference && npm ci
	$(BIN)/python tools/spine_reference/conformance.py $(EXAMPLES) --markdown $(CONFORMANCE_ARGS)

SKELETON ?= tests/spine/mesh42.json
PIXELS_ARGS ?=
spine-pixels: $(STAMP)
	cd tools/spine_reference && npm ci
	$(BIN)/python tools/spine_reference/pixels.py $(SKELETON) $(PIXELS_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check sakuga_render tests
	$(BIN)/mypy

clean:
	rm -rf out $(VENV)
