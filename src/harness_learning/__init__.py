"""harness_learning: learning force-gentle cable-routing paths for a Franka Panda.

Everything in this package except ``harness_learning.ros`` is free of rospy.
"""
