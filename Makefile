# videodrive — `make bench` and `make test` work on a fresh machine with Python 3.11.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
# Caches (generated synthetic clips, perception caches) stay inside the project, ignored by git.
export VIDEODRIVE_CACHE_DIR ?= $(CURDIR)/.cache/videodrive
# The read-only data folder beside the checkout (real clips, stills, models), when there is one:
# `videodrive perceive --evaluate` reads it through $VIDEODRIVE_DATA (empty: not there).
export VIDEODRIVE_DATA ?= $(wildcard $(abspath $(CURDIR)/../shared/data))

.PHONY: install bench report paper-fast driving driving-lane closed-loop closed-loop-agent-view generalise lint docs test test-slow benchmarks clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[test]'
	touch $@

install: $(VENV)/.installed

# `make bench` trains into its own store under .cache/ (resumed when interrupted; `make clean` removes it) and
# writes its reports beside that store, never over the committed reports/; `make report` alone regenerates
# reports/ from the committed store of the run behind them (results/default).
BENCH_PROFILE ?= default
BENCH_RESULTS ?= .cache/bench/$(BENCH_PROFILE)
BENCH_REPORTS ?= $(BENCH_RESULTS)-reports
# More arguments for `videodrive bench` (e.g. BENCH_ARGS="--envs desert --seeds 2").
BENCH_ARGS ?=
RESULTS ?= results/default
# Runs at a time: auto = the usable cores at 1 thread a run, capped by the memory the grid's agents need.
WORKERS ?= auto

## bench: the default profile (real clips when the data folder is there, else the embedded synthetic clips, and
## both highway adapters); resumes an interrupted run; writes its reports to $(BENCH_REPORTS). BENCH_PROFILE names
## another profile (its store: .cache/bench/<profile>), BENCH_ARGS adds arguments
bench: install
	$(BIN)/videodrive bench --profile $(BENCH_PROFILE) --workers $(WORKERS) --resume --results $(BENCH_RESULTS) --reports $(BENCH_REPORTS) $(BENCH_ARGS)
	@echo "make bench: the reports of this run are in $(BENCH_REPORTS); compare it with the committed run:" \
		"$(BIN)/videodrive report --compare $(RESULTS) $(BENCH_RESULTS)"

## report: regenerate reports/, reports/paper-fast/, reports/driving/, reports/driving-frames/, reports/generalise/,
## reports/closed-loop/, reports/closed-loop-agent-view/ and reports/driving-lane/ from the committed result stores,
## with the README's blocks of default, paper-fast and driving, the blocks of the generalise, closed-loop and
## driving-lane stores' own README.md, and reports/paper.md (the paper's Tables 1 and 2 beside paper-fast's), without
## running anything
report: install
	$(BIN)/videodrive report --results $(RESULTS) --reports reports --readme README.md
	$(BIN)/videodrive report --results results/generalise --reports reports/generalise --readme results/generalise/README.md
	$(BIN)/videodrive report --results results/paper-fast --reports reports/paper-fast --readme README.md --paper reports/paper.md
	$(BIN)/videodrive report --results results/driving --reports reports/driving --readme README.md
	$(BIN)/videodrive report --results results/driving-frames --reports reports/driving-frames
	$(BIN)/videodrive report --results results/closed-loop --reports reports/closed-loop --readme results/closed-loop/README.md
	$(BIN)/videodrive report --results results/closed-loop-agent-view --reports reports/closed-loop-agent-view --readme results/closed-loop-agent-view/README.md
	$(BIN)/videodrive report --results results/driving-lane --reports reports/driving-lane --readme results/driving-lane/README.md

## paper-fast: the paper's 1500 episodes on the fast preset (22.5 h of CPU here): resumes results/paper-fast, so run it
## in slices (stop it at any point; commit the finished runs, and its reports/paper-fast/ once the grid is complete)
paper-fast: install
	$(BIN)/videodrive bench --profile paper-fast --workers $(WORKERS) --resume --results results/paper-fast --reports reports/paper-fast

## driving: the default grid with the reward paid per frame of road, steady lane edges, the angle read from the lane
## and the PG/A2C settings chosen against the lock-in on one action (hours): resumes results/driving, so run it in
## slices; its reports go to reports/driving/
driving: install
	$(BIN)/videodrive bench --profile driving --workers $(WORKERS) --resume --results results/driving --reports reports/driving

## driving-lane: the driving profile's options with the steering read from the lane and the actors' heads started near
## uniform, the paper's learners and both baselines on the three real clips (about half an hour on 2 workers):
## resumes results/driving-lane; its reports go to reports/driving-lane/
driving-lane: install
	$(BIN)/videodrive bench --profile driving-lane --workers $(WORKERS) --resume --results results/driving-lane --reports reports/driving-lane

## closed-loop: the paper's learners and both baselines on the synthetic scenarios, trained on the recorded clip and in
## its closed loop, each clip-trained policy tested in both (hours): resumes results/closed-loop, so run it in slices;
## its reports go to reports/closed-loop/
closed-loop: install
	$(BIN)/videodrive bench --profile closed-loop --workers $(WORKERS) --resume --results results/closed-loop --reports reports/closed-loop

## closed-loop-agent-view: the clip-trained half of closed-loop again with the view re-projected to where the agent
## drives (VideoDrive-v0's view = "agent"), each policy tested on the clip and in the closed loop (about an hour on
## 2 workers): resumes results/closed-loop-agent-view; its reports go to reports/closed-loop-agent-view/
closed-loop-agent-view: install
	$(BIN)/videodrive bench --profile closed-loop-agent-view --workers $(WORKERS) --resume --results results/closed-loop-agent-view --reports reports/closed-loop-agent-view

## generalise: leave-one-clip-out over the seven shared clips, every agent, 3 seeds (hours; Table 3): resumes
## results/generalise, so run it in slices; its reports go to reports/generalise/ (not part of `make bench`)
generalise: install
	$(BIN)/videodrive bench --profile generalise --workers $(WORKERS) --resume --results results/generalise --reports reports/generalise

## lint: ruff over the tree, as pyproject.toml's [tool.ruff] configures it (pycodestyle, pyflakes). `ruff format
## --check` is not part of it: the tree's hand-aligned continuation lines are not ruff format's layout.
lint: install
	$(BIN)/ruff check .

## docs: the guides of docs/ and the API reference drawn from the docstrings (mkdocs.yml), built offline with
## --strict (a broken link or a docstring that does not render fails it) into .cache/site; open .cache/site/index.html
docs: install
	$(BIN)/pip install -q -e '.[docs]'
	@# `python -m`: the mkdocs script would put .venv/bin first on the path, where griffe takes the `videodrive`
	@# console script for the package.
	$(BIN)/python -m mkdocs build --strict --quiet

## test: the test suite (long runs and benchmarks skipped)
test: install
	$(BIN)/pytest -q

## test-slow: only the long runs (full training, the paper profile)
test-slow: install
	$(BIN)/pytest -q -m slow

## benchmarks: speed and memory benchmarks (pytest-benchmark)
benchmarks: install
	$(BIN)/pytest -q tests/benchmarks --benchmark-only -m 'not slow or slow' -s

clean:
	rm -rf $(VENV) .cache .pytest_cache
