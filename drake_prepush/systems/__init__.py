"""Execution layer: plans run on a simulated Franka Panda in a Drake systems diagram.

Modules, in the order they build on each other:
  panda     -- the primitive Panda URDF generated from the FCI kinematics (no mesh files needed);
  models    -- the object (extruded scenario polygon) and the fixture slabs (one per pusher);
  station   -- the diagram: discrete SAP MultibodyPlant + SceneGraph, point-contact pads, force-limited
               pinch, joint PD, DifferentialInverseKinematicsIntegrator, optional MeshcatVisualizer;
  execute   -- plan (drake_prepush.plan.ExecutablePlan) -> gripper motion (transfer, approach, push, retract), the in-grasp pose log.

`prepush simulate` (drake_prepush.commands.simulate) and scripts/sim_eval.py are the entry points.
"""
