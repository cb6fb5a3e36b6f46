"""The bilateral teleoperation diagram: its config, its two sides, the mapping system between
them, what it returns, its Meshcat replay and the split run on two cores.

Port conventions, used by every LeafSystem of the package and by the bilateral diagram:

* A **pose** on a vector port is 7 numbers ``[p_WE (3), quaternion wxyz (4)]``: the
  position of the end effector E in the world W, then the unit quaternion of ``R_WE`` as
  ``[w, x, y, z]`` (the order of :mod:`drake_teleop.mappings.quaternion` and of
  ``pydrake.common.eigen_geometry.Quaternion.wxyz()``).
* A **spatial velocity** is 6 numbers in Drake's order ``[w_WE_W (3), v_WE_W (3)]``:
  angular velocity then translational velocity of E's origin, both in the world frame.
* A **wrench** (spatial force) is 6 numbers ``[torque (3), force (3)]`` in the world
  frame, about the end effector origin (Drake's ``SpatialForce`` order).

Mappings take positions/linear velocities (D = 3) and quaternions/angular velocities
separately; :class:`PoseMappingSystem` splits and joins these vectors.
"""
