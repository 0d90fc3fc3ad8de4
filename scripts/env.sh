# Source this to work in the package's environment: the venv and the catkin devel space.
_hl_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_hl_root/.venv/bin/activate"
source "$_hl_root/.ws/devel/setup.bash"
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-osmesa}"
export ROS_HOME="${ROS_HOME:-$_hl_root/.ws/ros_home}"
unset _hl_root
