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

# Unit tests on 2 xdist workers (the machine's 2 cores), one file per worker at a time
# (--dist loadfile: a module's fixtures are built once); test/unit/conftest.py hands out the
# long files first. HL_PYTEST_WORKERS=0 runs them serially in this process.
echo "=== pytest"
t0=$SECONDS
python -m pytest -q -p no:cacheprovider -n "${HL_PYTEST_WORKERS:-2}" --dist loadfile test/unit \
  --junitxml="$results/pytest.xml" || status=1
echo "=== pytest took $((SECONDS - t0)) s"

echo "=== gtest"
"$HL_WS/devel/lib/harness_learning/test_core" --gtest_output="xml:$results/gtest.xml" \
  | tail -3 || status=1

# The rostests, each on a master of its own (a free port). SOLO first, alone: their margins
# are wall-clock ones that another test's load has broken (the tare's score change under drift
# is 1.1-1.6 % against its 2 % limit, 2.26 % once beside the simulation lane; move_to's IK has a
# wall-clock limit; learning_server_clock_start replays a start-up race on a wall-clock
# thread). Then two lanes at once: LIGHT, the other tests without a simulation
# (ideal_robot_node, single nodes: ~0.7 of a core, wall-clock limits widened for a loaded
# machine), and every remaining test, a new one too (MuJoCo as fast as the CPU allows:
# CPU-bound, in simulated time) at nice 10, so that the light lane's nodes get the CPU they ask
# for first. When the light lane is done it takes heavy tests too: each lane claims the next one
# not yet claimed, harness_resume (the longest) first, so no core idles while one test ends the
# run. HL_ROSTEST_LANES=1 runs all of them one after another.
SOLO="learning_server_tare move_to learning_server_clock_start"
LIGHT="board_markers camera_node contact_force learning_server_cancel learning_server_faults
  learning_server_fuzz learning_server_goals learning_server_hardening trial_bag view_robot"
rostest_one() {  # rostest_one NAME [nice...]: one rostest, log in test-results/rostest/NAME.log
  local name="$1"; shift
  local t0=$SECONDS rc=0
  "$@" rostest --results-base-dir="$results/rostest" harness_learning "$name.test" \
    >"$results/rostest/$name.log" 2>&1 || rc=$?
  echo "=== rostest $name: $([ $rc -eq 0 ] && echo passed || echo "FAILED ($rc)") in $((SECONDS - t0)) s"
  [ $rc -eq 0 ] || echo "$name" >>"$results/rostest/failed.txt"
}
rostest_lane() {  # rostest_lane NAMES [nice...]: in order, those no other lane has claimed
  local names="$1" name; shift
  for name in $names; do
    mkdir "$results/rostest/claimed/$name" 2>/dev/null && rostest_one "$name" "$@"
  done
}
LONGEST="harness_resume"
solo="" heavy="" light=""
for t in test/rostest/*.test; do
  [ -e "$t" ] || continue
  name="$(basename "$t" .test)"
  if [[ " $(echo $SOLO) " == *" $name "* ]]; then solo+=" $name"
  elif [[ " $(echo $LIGHT) " == *" $name "* ]]; then light+=" $name"
  elif [ "$name" = "$LONGEST" ]; then heavy="$name$heavy"
  else heavy+=" $name"; fi
done
# created once here, not by two rostests at once
mkdir -p "$results/rostest/harness_learning" "$results/rostest/claimed"
t0=$SECONDS
rostest_lane "$solo"
if [ "${HL_ROSTEST_LANES:-2}" = 1 ]; then
  rostest_lane "$heavy $light"
else
  rostest_lane "$heavy" nice -n 10 &
  rostest_lane "$light"
  rostest_lane "$heavy" nice -n 10
  wait
fi
echo "=== rostest took $((SECONDS - t0)) s"
if [ -s "$results/rostest/failed.txt" ]; then
  status=1
  while read -r name; do
    echo "=== rostest $name failed; the end of test-results/rostest/$name.log:"
    tail -30 "$results/rostest/$name.log"
  done <"$results/rostest/failed.txt"
fi

python scripts/junit_summary.py "$results" || status=1
exit $status
