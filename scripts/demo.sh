#!/usr/bin/env bash
# `make demo` (after `make setup`): learns spc1 in the simulation, headless, with a trial budget
# that ends within 15 minutes on the 2-core development machine, then prints where the run
# directory, the figures and the table are.
#   DEMO_BUDGET  trials (default 120: thirty batches of 4 of the default learner, bo; 2.5-4.5 s per trial measured)
#   DEMO_SEED    seed of the learner and of the simulated sensor noise (default 0)
#   DEMO_RUN_DIR run directory (default runs/demo_spc1_<date>_<time>)
set -eo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
# shellcheck disable=SC1091
source scripts/env.sh  # the ROS set-up scripts read unset variables: -u only after them
set -u
budget="${DEMO_BUDGET:-120}"
seed="${DEMO_SEED:-0}"
run_dir="${DEMO_RUN_DIR:-$root/runs/demo_spc1_$(date +%Y%m%d_%H%M%S)}"
mkdir -p "$(dirname "$run_dir")"
# A master of its own on a free port, so a roscore already running is left alone.
port="$(python -c 'import socket; s = socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')"
export ROS_MASTER_URI="http://localhost:$port"
echo "demo: learning spc1 in simulation, budget $budget trials, seed $seed"
echo "demo: run directory $run_dir (log: $run_dir.log)"
start=$SECONDS
roslaunch -p "$port" harness_learning learn.launch task:=spc1 sim:=true rviz:=false \
  budget:="$budget" seed:="$seed" run_dir:="$run_dir" 2>&1 | tee "$run_dir.log" \
  | grep --line-buffered -v "goal handle that we're not tracking" \
  | grep --line-buffered -E "trial [0-9]+/|progress |learning stopped|report written|ERROR|Traceback" || true
if [ ! -s "$run_dir/report.md" ]; then
  echo "demo: FAILED after $((SECONDS - start)) s: no report in $run_dir (see $run_dir.log)" >&2
  exit 1
fi
echo
echo "demo: done in $(((SECONDS - start) / 60)) min $(((SECONDS - start) % 60)) s"
echo "  run directory: $run_dir"
echo "  trials:        $run_dir/trials.jsonl ($(wc -l <"$run_dir/trials.jsonl") trials)"
echo "  best path:     $run_dir/best_path.yaml"
echo "  figures:       $(ls "$run_dir"/*.png | tr '\n' ' ')"
echo "  table:         $run_dir/report.md"
echo
cat "$run_dir/report.md"
