# semfuse developer commands. `make demo` and `make test` work on a fresh machine:
# they create the virtual environment first when it is missing or out of date.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TRAIN_STAMP := $(VENV)/.installed-train
SAMPLE := sample_logs/urban_flight.mcap

.PHONY: setup setup-train demo test test-fast lint format bench compare-paper sample models clean

setup: $(STAMP)

# The tests also run the training code (scripts/, semfuse adapt) and `semfuse batch
# --engine ray`: the optional train and ray extras (ray: an 80 MB wheel, installed in
# seconds; its test adds about a minute).
setup-train: $(TRAIN_STAMP)

$(TRAIN_STAMP): $(STAMP)
	@echo "==> installing the train and ray extras (torch CPU, onnx, ray) into $(VENV)"
	@$(BIN)/python -m pip install --quiet -e '.[dev,train,ray]' 2>&1 | grep -v "is ignored" || true
	@$(BIN)/python -c "import torch, onnx, ray" \
		|| { echo "error: the train or ray extra failed to install; see the pip output above"; exit 1; }
	@touch $(TRAIN_STAMP)

$(STAMP): pyproject.toml scripts/setup_system.sh
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@echo "==> installing semfuse and its dev tools into $(VENV) (first time: a few minutes)"
	@$(BIN)/python -m pip install --quiet --upgrade pip 2>&1 | grep -v "is ignored" || true
	@$(BIN)/python -m pip install --quiet -e '.[dev]' 2>&1 | grep -v "is ignored" || true
	@$(BIN)/python -c "import semfuse_cli, rosbags, mcap, onnxruntime, cv2, typer" \
		|| { echo "error: the Python install failed; see the pip output above"; exit 1; }
	@bash scripts/setup_system.sh $(BIN)/python
	@touch $(STAMP)

demo: setup
	@test -e $(SAMPLE) || $(MAKE) --no-print-directory sample
	$(BIN)/semfuse info $(SAMPLE)
	$(BIN)/semfuse process $(SAMPLE) -o runs/urban_flight --overwrite --models sim
	$(BIN)/semfuse evaluate runs/urban_flight --ground-truth $(SAMPLE:.mcap=.ply)
	$(BIN)/python scripts/check_report.py runs/urban_flight --screenshot runs/urban_flight_report.png

test: setup-train
	$(BIN)/python -m pytest -q

# The quick loop: everything but the end-to-end runs and real processes (marker `slow`).
test-fast: setup-train
	$(BIN)/python -m pytest -q -m "not slow"

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/python scripts/check_sizes.py

format: setup
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: setup
	$(BIN)/python scripts/bench/bench_process.py --make-flights
	@# bench_alternate.py compares variants it is given (--variant), so it runs by hand.
	@for f in $(filter-out scripts/bench/bench_alternate.py,$(wildcard scripts/bench/bench_*.py)); do \
		echo "==> $$f"; $(BIN)/python $$f || exit 1; done

# The paper's method (--preset paper) and semfuse's defaults on the sample: both Table II rows.
compare-paper: setup
	@test -e $(SAMPLE) || $(MAKE) --no-print-directory sample
	$(BIN)/python scripts/compare_paper.py $(SAMPLE) --models sim

sample: setup
	$(BIN)/python scripts/make_sample.py sample_logs

models: setup-train
	$(BIN)/python scripts/train_models.py

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache .hypothesis
