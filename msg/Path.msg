# A tool path: straight segments through the waypoints, constant tool orientation.
Header header                            # frame_id: frame of the positions (e.g. panda_link0)
string name                              # task or sub-path name, e.g. spc1
harness_learning/Waypoint[] waypoints    # first is the start, last the end
geometry_msgs/Quaternion orientation     # TCP orientation in header.frame_id, constant along the path
float64 speed                            # Cartesian TCP speed along the path [m/s]
