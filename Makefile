# The two commands a newcomer runs: `make demo` and `make test`. Each sets itself up.
.PHONY: setup build test demo lint bench clean harness board-check

setup:
	@bash scripts/setup.sh

build: setup

test: setup
	@bash scripts/run_tests.sh

demo: setup
	@bash scripts/demo.sh

# Every bench/*.py in turn, run from a new temporary directory (the files they write land there,
# not in the tree); exits non-zero when any failed. BENCH_ARGS=--quick: each one's small sample.
BENCH_ARGS ?=
bench: setup
	@bash -c 'source scripts/env.sh && root="$$PWD" && out="$$(mktemp -d -t hl_bench.XXXXXX)" \
	  && cd "$$out" && echo "== working directory $$out" && failed="" \
	  && for b in "$$root"/bench/*.py; do echo "== bench/$${b##*/} $(BENCH_ARGS)"; \
	       python "$$b" $(BENCH_ARGS) || failed="$$failed bench/$${b##*/}"; done \
	  && if [ -n "$$failed" ]; then echo "== failed:$$failed"; exit 1; fi; echo "== all passed"'

# The whole harness in the simulation: six sub-paths learned in order, the final run,
# DIR/report.md. HARNESS_RESUME=true continues a stopped one.
HARNESS_DIR ?= runs/harness
HARNESS_BUDGET ?= 32
HARNESS_RESUME ?= false
harness: setup
	@bash -c 'source scripts/env.sh && rosrun harness_learning route_harness run_dir:=$(abspath $(HARNESS_DIR)) budget:=$(HARNESS_BUDGET) resume:=$(HARNESS_RESUME)'

# The thesis board's generated tasks run in the simulation (board_check: 6 of 6 inserted, the
# final run routing all three cables); outside `make test`'s unit suite for its length.
board-check: setup
	@bash -c 'source scripts/env.sh && python -m pytest -q -p no:cacheprovider test/board'

clean:
	rm -rf "$$(bash -c 'source scripts/workspace.sh && echo $$HL_WS')" .ws .stamps test-results
