# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow test-paper test-all mutation install clean bench results

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	SDL_VIDEODRIVER=dummy $(VENV)/bin/cabletow run --policy best --scenario narrow_gap --seed 0 \
		--video runs/demo/narrow_gap.mp4 --plot runs/demo/narrow_gap.png

test: $(STAMP)
	SDL_VIDEODRIVER=dummy $(PY) -m pytest -q -m "not slow" tests

# the slow tests only (full expert episodes, training runs): long, not part of `make test`
test-slow: $(STAMP)
	SDL_VIDEODRIVER=dummy $(PY) -m pytest -q -m slow --durations=5 tests

# the slow tests of the paper-level claims (marker `paper`: narrow gap with a slack cable, diagonal gap,
# clutter, scaling_gap with 1, 2, 3 and 6 robots, PPO beating random): what CI adds to `make test`
test-paper: $(STAMP)
	SDL_VIDEODRIVER=dummy $(PY) -m pytest -q -m "slow and paper" --durations=10 tests

test-all: test test-slow

# mutation testing of the modules and tests set in pyproject.toml [tool.mutmut] (docs/testing.md); one worker,
# stopped after MUTATION_TIMEOUT seconds (mutmut keeps what it finished; `mutmut results` lists the survivors)
MUTATION_TIMEOUT ?= 1200
$(VENV)/.mutation: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,mutation]'
	touch $@

mutation: $(VENV)/.mutation
	rm -rf mutants
	SDL_VIDEODRIVER=dummy MPLBACKEND=Agg timeout $(MUTATION_TIMEOUT) $(VENV)/bin/mutmut run --max-children 1 \
		|| test $$? -eq 124
	$(VENV)/bin/mutmut results

# every published result: the jobs of configs/results.yaml (docs/results/*.json, figures), then the result tables of README.md and docs/results.md
results: $(STAMP)
	SDL_VIDEODRIVER=dummy $(VENV)/bin/cabletow report run

bench: $(STAMP)
	$(VENV)/bin/cabletow bench env --json runs/bench/env.json

clean:
	rm -rf $(VENV) runs build *.egg-info mutants
