//! Messages between the gripper bridge and a controller (filled in with the bridge).
