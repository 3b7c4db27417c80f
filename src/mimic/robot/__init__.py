"""Robot execution: UR5e kinematics, Cartesian -> joint planning, timing, release trigger, export."""
