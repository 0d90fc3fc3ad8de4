# Source this to work in the package's environment: the venv and the catkin devel space
# (built by scripts/setup.sh in $HL_WS, outside the repository: see scripts/workspace.sh).
_hl_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
# shellcheck disable=SC1091
source "$_hl_root/scripts/workspace.sh"
if [ ! -f "$HL_WS/devel/setup.bash" ]; then
  echo "env.sh: no devel space in $HL_WS: run 'make setup' (bash scripts/setup.sh) first" >&2
  unset _hl_root
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_hl_root/.venv/bin/activate"
# shellcheck disable=SC1091
source "$HL_WS/devel/setup.bash"
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-osmesa}"
# One BLAS thread per process: the project's matrices are small and its processes share the
# cores (MuJoCo, nodes, workers); OpenBLAS's threads then spin on each other (a 100x100 solve
# took 32 ms under load instead of 0.18 ms). The learners' asks do not change with it (bo, GA:
# bit for bit; CMA-ES's eigendecomposition moves in the 13th digit).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
export ROS_HOME="${ROS_HOME:-$HL_WS/ros_home}"
unset _hl_root
