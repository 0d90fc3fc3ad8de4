# Sourced by setup.sh, env.sh and run_tests.sh: sets HL_WS, the catkin workspace of this clone.
# The workspace lives outside the repository (so that nothing in the tree links back into
# itself), one per clone: ${XDG_CACHE_HOME:-$HOME/.cache}/harness_learning/<name>-<hash of path>.
# HARNESS_WS overrides the location.
_hl_repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
if [ -n "${HARNESS_WS:-}" ]; then
  HL_WS="$HARNESS_WS"
else
  HL_WS="${XDG_CACHE_HOME:-$HOME/.cache}/harness_learning/$(basename "$_hl_repo")-$(printf %s "$_hl_repo" | sha256sum | cut -c1-12)"
fi
export HL_WS
unset _hl_repo
