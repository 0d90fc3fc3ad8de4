# The two commands a newcomer runs: `make demo` and `make test`. Each sets itself up.
.PHONY: setup build test demo lint bench clean

setup:
	@bash scripts/setup.sh

build: setup

test: setup
	@bash scripts/run_tests.sh

demo: setup
	@bash scripts/demo.sh

bench: setup
	@bash -c 'source scripts/env.sh && for b in bench/*_bench.py; do echo "== $$b"; python $$b || exit 1; done'

clean:
	rm -rf "$$(bash -c 'source scripts/workspace.sh && echo $$HL_WS')" .ws .stamps test-results
