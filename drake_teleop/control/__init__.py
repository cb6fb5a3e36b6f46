"""Robot control: the Cartesian impedance controller, the gripper controller and the torque
guard."""
