<?xml version="1.0"?>
<package format="2">
  <name>drake_teleop_models</name>
  <version>0.1.0</version>
  <description>
    Robot and object models for drake_teleop: a Franka Emika Panda arm and hand built
    from Franka's published kinematic, limit and identified inertial parameters, with
    primitive collision geometry, and a valve (block, revolute handle) for the
    valve-turning experiment.
  </description>
  <maintainer email="drake_teleop@example.com">drake_teleop</maintainer>
  <license>BSD-3-Clause</license>
</package>
