#!/usr/bin/env python3
"""sim_node with a fault injector: the real node, whose world gets a 1e12 N push on one
segment of the SPC at the `~diverge_at_step`-th physics step of each of the first
`~diverging_trials` trials (MuJoCo's qacc check then fires: a real divergence). Everything
else is sim_node itself."""

import rospy

from harness_learning.ros import sim_node

PUSH = 1e12  # [N] on one bundle segment: no step survives it


def main() -> None:
    advance = sim_node.SimNode._advance_world
    left = {"trials": None}

    def diverging_advance(self) -> None:
        if left["trials"] is None:
            left["trials"] = int(rospy.get_param("~diverging_trials", 1))
        at = int(rospy.get_param("~diverge_at_step", 300))
        if self._frozen or self._kl + 1 != at or left["trials"] <= 0:
            return advance(self)
        left["trials"] -= 1
        world = self.world
        world.data.xfrc_applied[world._cables["spc"][6], :3] = [0.0, 0.0, PUSH]
        try:
            return advance(self)
        finally:
            world.data.xfrc_applied[:] = 0.0

    sim_node.SimNode._advance_world = diverging_advance
    sim_node.main()


if __name__ == "__main__":
    main()
