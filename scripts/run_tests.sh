#!/usr/bin/env bash
# Runs every suite (lint, pytest, gtest, rostest), writes JUnit XML under test-results/
# and ends with one summary line of counts. Exits non-zero on any failure.
set -o pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
# shellcheck disable=SC1091
source scripts/env.sh
results="$root/test-results"
rm -rf "$results"; mkdir -p "$results/rostest"
status=0

step() {  # step NAME COMMAND...: run one check, record it as a JUnit case.
  local name="$1"; shift
  echo "=== $name"
  local t0=$SECONDS
  if "$@" >"$results/$name.log" 2>&1; then
    python scripts/junit_summary.py --record "$results/$name.xml" "$name" pass $((SECONDS - t0))
  else
    tail -40 "$results/$name.log"
    python scripts/junit_summary.py --record "$results/$name.xml" "$name" fail $((SECONDS - t0))
    status=1
  fi
}

cpp_files=$(git ls-files 'src/core/*.cpp' 'src/core/*.hpp' 'src/ros_nodes/*.cpp' 'test/gtest/*.cpp' 2>/dev/null)
step lint-ruff ruff check src nodes test bench scripts
step lint-clang-format clang-format --dry-run -Werror $cpp_files
step lint-catkin catkin_lint -W1 --strict --ignore missing_directory "$root"

echo "=== pytest"
python -m pytest -q -p no:cacheprovider test/unit --junitxml="$results/pytest.xml" || status=1

echo "=== gtest"
"$HL_WS/devel/lib/harness_learning/test_core" --gtest_output="xml:$results/gtest.xml" \
  | tail -3 || status=1

for t in test/rostest/*.test; do
  [ -e "$t" ] || continue
  echo "=== rostest $t"
  rostest --results-base-dir="$results/rostest" harness_learning "$(basename "$t")" \
    >"$results/rostest/$(basename "$t" .test).log" 2>&1 \
    || { tail -30 "$results/rostest/$(basename "$t" .test).log"; status=1; }
done

python scripts/junit_summary.py "$results" || status=1
exit $status
