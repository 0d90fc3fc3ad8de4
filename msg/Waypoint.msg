# One point of a tool path.
geometry_msgs/Point position  # TCP position [m] in the path's header frame
bool mutable                  # true: the learner may move it within its bound
