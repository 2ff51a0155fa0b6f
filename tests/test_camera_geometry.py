"""The flat-ground homography agrees with what pybullet renders."""

import numpy as np
import pytest

from alignav.models.geometry import ground_homography, project_points
from alignav.sim.robot import HuskyRobot
from alignav.sim.scene import Scene, pybullet
from alignav.sim.worlds import parse_world

FLAT = parse_world({"size_m": [8, 8], "ground": "cement"}, "flat")


def _marker(scene: Scene, x: float, y: float) -> None:
    half = [0.015, 0.015, 0.0005]
    vis = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[1, 0, 0, 1],
                                     physicsClientId=scene.client)
    pybullet.createMultiBody(0, -1, vis, [x, y, 0.0006], physicsClientId=scene.client)


@pytest.mark.parametrize("renderer", ["tiny", "egl"])
def test_ground_point_lands_on_the_rendered_marker(renderer):
    try:
        scene = Scene(FLAT, seed=0, renderer=renderer, photos=False)
    except RuntimeError as err:
        pytest.skip(str(err))
    with scene:
        robot = HuskyRobot(scene, (2.0, 4.0), 0.3, np.random.default_rng(0))
        marks = [(3.2, 4.5), (3.8, 3.9), (4.5, 5.1)]
        for m in marks:
            _marker(scene, *m)
        world_from_base = robot.world_from_footprint()
        img = robot.render().astype(int)
        red = (img[..., 0] > 180) & (img[..., 1] < 80) & (img[..., 2] < 80)
        uv, depth = project_points(robot.camera, world_from_base, np.array([[x, y, 0.0] for x, y in marks]))
        assert np.all(depth > 0)
        # The same points through the 3x3 ground homography (flat ground, z = 0).
        hw = np.array([[x, y, 1.0] for x, y in marks]) @ ground_homography(robot.camera, world_from_base).T
        np.testing.assert_allclose(hw[:, :2] / hw[:, 2:], uv, atol=1e-6)
        for u, v in uv:
            r0, r1 = int(v) - 25, int(v) + 25
            c0, c1 = int(u) - 25, int(u) + 25
            rows, cols = np.nonzero(red[max(r0, 0):r1, max(c0, 0):c1])
            assert len(rows) > 4, f"marker not rendered near ({u:.1f}, {v:.1f})"
            centre = np.array([cols.mean() + max(c0, 0), rows.mean() + max(r0, 0)])
            assert np.linalg.norm(centre - [u, v]) <= 2.0, (centre, (u, v))


def test_the_camera_sees_the_terrain_the_physics_feels():
    """Texture and terrain map agree: looking at the bricks region shows red, looking at the lawn shows green."""
    world = parse_world({"size_m": [8, 8], "ground": "grass", "regions": [{"terrain": "red_bricks", "rect": [3, 0, 8, 3]}]})
    with Scene(world, seed=0, renderer="tiny") as scene:
        colours = {}
        for y in (1.5, 5.5):
            robot = HuskyRobot(scene, (3.5, y), 0.0, np.random.default_rng(0))
            colours[scene.terrain_name_at(4.8, y)] = robot.render()[300:, 200:440].reshape(-1, 3).mean(0)
            pybullet.removeBody(robot.body, physicsClientId=scene.client)
    r, g, _ = colours["red_bricks"]
    assert r > 1.5 * g
    r, g, _ = colours["grass"]
    assert g > r
