// placeholder until the kinematics helper lands
