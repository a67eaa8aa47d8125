# The two commands: `make demo` and `make test`. Each runs setup first (idempotent, fast
# when nothing changed), so on a fresh clone each is one command.
SHELL := /bin/bash
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
ENV := source $(ROOT)/.venv/bin/activate && source $(ROOT)/ros2_ws/install/setup.bash && \
       export ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
PYTEST_ARGS ?=

.PHONY: setup test demo clean

setup:
	@bash $(ROOT)/tools/setup.sh

test: setup
	@$(ENV) && cd $(ROOT) && python -m pytest $(PYTEST_ARGS)

demo: setup
	@$(ENV) && hop demo

# The paper's study (SPEC §5): 678 take-offs, results, figures and report in out/paper/.
.PHONY: study
study: setup
	@$(ENV) && cd $(ROOT) && hop study config/studies/paper.yaml --out out/paper

clean:
	rm -rf $(ROOT)/ros2_ws/build $(ROOT)/ros2_ws/install $(ROOT)/ros2_ws/log $(ROOT)/ros2_ws/config

# Property-based fuzzing of the CLI's contract (tests/fuzz): ten times the CI budget of random
# examples; prints each test's counts by outcome (exit 0 valid / exit 2 bad input / exit 1 run failed).
.PHONY: fuzz
fuzz: setup
	@$(ENV) && cd $(ROOT) && HOP_FUZZ_EXAMPLES=$${HOP_FUZZ_EXAMPLES:-10} HOP_FUZZ_RANDOM=1 \
		python -m pytest -s -q -p no:cacheprovider tests/fuzz $(PYTEST_ARGS)

# Every benchmark, quickly, as one table of figures against their goals (benchmarks/run_all.py);
# installs the benchmark-only packages (benchmarks/requirements.txt: MuJoCo) first.
.PHONY: bench
bench: setup
	@$(ENV) && cd $(ROOT) && python -m pip install --disable-pip-version-check -q -r benchmarks/requirements.txt \
		&& python benchmarks/run_all.py $(BENCH_ARGS)
