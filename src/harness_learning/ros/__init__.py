"""Thin rospy adapters around the pure core (the only place that imports rospy)."""
