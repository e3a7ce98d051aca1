"""Execution layer: plans run on a simulated Franka Panda in a Drake systems diagram.

Modules, in the order they build on each other:
  panda     -- the primitive Panda URDF generated from the FCI kinematics (no mesh files needed);
  models    -- the object (extruded scenario polygon) and the fixture slabs (one per pusher);
  station   -- the diagram: discrete SAP MultibodyPlant + SceneGraph, point-contact pads, force-limited
               pinch, joint PD, DifferentialInverseKinematicsIntegrator, optional MeshcatVisualizer;
  planfile  -- plan files read for execution and checked against the station's scenario;
  execute   -- plan -> gripper motion (transfer, approach, push, retract), the in-grasp pose log;
  plan_scene -- a plan itself drawn and animated in Meshcat (no robot), for `prepush view`.

`prepush simulate` (drake_prepush.commands.simulate), `prepush view` and scripts/sim_eval.py are the entry points.
"""
