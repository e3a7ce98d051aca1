"""The generated Panda has the FCI kinematics: its flange pose equals the published DH chain."""

import math

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_prepush.systems import panda

# Franka FCI documentation, Craig's modified DH: (a_{i-1}, d_i, alpha_{i-1}) for joints 1..7, flange.
FCI_DH = [(0, 0.333, 0), (0, 0, -math.pi / 2), (0, 0.316, math.pi / 2), (0.0825, 0, math.pi / 2),
          (-0.0825, 0.384, -math.pi / 2), (0, 0, math.pi / 2), (0.088, 0, math.pi / 2), (0, 0.107, 0)]


def dh_flange(q):
    pose = np.eye(4)
    for (a, d, alpha), theta in zip(FCI_DH, list(q) + [0.0]):
        ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
        pose = pose @ np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa],
                                [st * sa, ct * sa, ca, d * ca], [0, 0, 0, 1]])
    return pose


@pytest.fixture(scope="module")
def plant():
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(panda.panda_urdf(panda.PadGeometry(0.0045, 0.003, 0.12)), "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0"))
    plant.Finalize()
    return plant


def test_structure(plant):
    assert plant.num_positions() == 9          # 7 arm joints + 2 fingers
    assert plant.num_constraints() == 1        # the <mimic> finger coupling
    lower, upper = plant.GetPositionLowerLimits()[:7], plant.GetPositionUpperLimits()[:7]
    np.testing.assert_allclose(lower, panda.ARM_POSITION_LOWER)
    np.testing.assert_allclose(upper, panda.ARM_POSITION_UPPER)


def test_flange_matches_fci_dh(plant):
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    flange = plant.GetFrameByName("panda_link8")
    for _ in range(50):
        q = rng.uniform(panda.ARM_POSITION_LOWER, panda.ARM_POSITION_UPPER)
        plant.SetPositions(context, np.concatenate([q, [0.01, 0.01]]))
        np.testing.assert_allclose(flange.CalcPoseInWorld(context).GetAsMatrix4(), dh_flange(q), atol=1e-12)


def test_home_pose_points_down_with_pinch_along_world_y(plant):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.concatenate([panda.HOME_Q, [0.01, 0.01]]))
    rotation = plant.GetFrameByName("panda_hand").CalcPoseInWorld(context).rotation().matrix()
    np.testing.assert_allclose(rotation[:, 2], [0, 0, -1], atol=1e-9)      # approach down
    np.testing.assert_allclose(abs(rotation[1, 1]), 1.0, atol=1e-9)       # fingers open along y
