"""The rendered scene: every named camera shows the arm large and whole, the target and the cube; the stage
(sky, floor, lights, cameras) changes nothing in the physics."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from psrab.envs import ENV_IDS
from psrab.envs.registration import make_task
from psrab.envs.simulation import build_model
from psrab.robot import ROBOTS
from psrab.robot.panda import PANDA
from psrab.robot.scene import TABLE_GEOM
from psrab.robot.stage import CAMERAS, look_at

WIDTH, HEIGHT = 160, 120


def segmentation(model: mujoco.MjModel, data: mujoco.MjData, camera: str) -> np.ndarray:
    """Geom id of every pixel (H, W), -1 where the sky shows."""
    renderer = mujoco.Renderer(model, HEIGHT, WIDTH)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera=camera)
    pixels = renderer.render()
    renderer.close()
    return np.where(pixels[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, pixels[..., 0], -1)


@pytest.fixture(scope="module")
def pick_scene():
    env = gym.make(ENV_IDS["pick-and-lift"], render_mode="rgb_array", width=WIDTH, height=HEIGHT)
    env.reset(seed=3)
    yield env
    env.close()


@pytest.mark.parametrize("camera", sorted(CAMERAS))
def test_every_camera_shows_the_whole_arm_large_with_the_cube_and_target(pick_scene, camera):
    model = pick_scene.unwrapped.model
    try:
        ids = segmentation(model, pick_scene.unwrapped.scene_data(), camera)
    except Exception as error:  # no OpenGL on this machine: .ci/run installs Mesa, so CI renders
        if "gl" not in str(error).lower():
            raise
        pytest.skip(f"no offscreen OpenGL here ({error})")
    arm = np.isin(ids, [i for i in range(model.ngeom) if model.geom(i).name.endswith("_c")])
    rows, cols = np.nonzero(arm)
    assert arm.mean() > 0.03, f"the arm covers only {arm.mean():.1%} of the {camera} frame"
    assert rows.min() > 0 and cols.min() > 0 and cols.max() < WIDTH - 1, "the arm is cut by the frame's edge"
    assert camera == "top" or rows.max() - rows.min() > 0.5 * HEIGHT  # the upright arm spans half the frame
    for name in ("cube", "table"):
        assert (ids == model.geom(name).id).any(), f"no {name} in the {camera} frame"
    target = model.body("lift_target").id
    assert np.isin(ids, np.flatnonzero(model.geom_bodyid == target)).any(), f"no target in the {camera} frame"
    assert (ids == -1).any() or camera == "top"  # the sky shows behind the arm


def test_frame_is_a_lit_picture_with_sky_and_shadows(pick_scene):
    frame = pick_scene.render()
    assert frame.shape == (HEIGHT, WIDTH, 3) and frame.std() > 20
    sky = frame[:10].reshape(-1, 3).mean(axis=0)
    assert sky[2] > sky[0] and sky.mean() > 150  # a light blue gradient, not a black void


def test_look_at_points_the_camera_at_the_target():
    position, target = np.array([1.0, -1.0, 1.0]), np.array([0.2, 0.1, 0.3])
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, look_at(position, target))
    viewing = -rotation.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(viewing, (target - position) / np.linalg.norm(target - position), atol=1e-12)
    assert rotation.reshape(3, 3)[2, 1] > 0  # image up points up


def test_the_stage_changes_no_physics():
    task = make_task("pick-and-lift", PANDA)
    bare = mujoco.MjSpec.from_file(str(PANDA.mjcf))
    task.build_scene(bare)
    models = [bare.compile(), build_model(task)]
    assert models[1].ngeom > models[0].ngeom and models[1].ncam == 3
    trajectories = []
    for model in models:
        data = mujoco.MjData(model)
        data.qpos[:7] = PANDA.start_pose
        data.qpos[-7:] = [0.45, 0.0, 0.025, 1, 0, 0, 0]
        data.ctrl[:7] = 0.3
        for _ in range(100):
            mujoco.mj_step(model, data)
        trajectories.append(np.concatenate([data.qpos, data.qvel, data.sensordata]))
    np.testing.assert_array_equal(*trajectories)


@pytest.mark.parametrize("robot", sorted(set(ROBOTS) - {"panda"}))
def test_every_arm_gets_the_pandas_table(robot):
    """panda.xml includes table.xml; the scene copies it into other arms: the same geom, material and texture."""
    models = PANDA.load_model(), ROBOTS[robot].load_model()
    arm_dependent = {"geom_bodyid", "geom_matid", "mat_texid", "tex_adr", "tex_pathadr", "tex_contenttypeadr"}
    for prefix, kind, name in [
        ("geom_", "geom", TABLE_GEOM),
        ("mat_", "material", TABLE_GEOM),
        ("tex_", "texture", "grid"),
    ]:
        rows = [getattr(model, kind)(name).id for model in models]
        for field in dir(models[0]):
            if field.startswith(prefix) and field not in arm_dependent | {"tex_data"}:
                np.testing.assert_array_equal(*(getattr(m, field)[i] for m, i in zip(models, rows, strict=True)), field)
    texture = [model.texture("grid").id for model in models]
    texels = [
        m.tex_data[m.tex_adr[i] :][: m.tex_width[i] * m.tex_height[i] * m.tex_nchannel[i]]
        for m, i in zip(models, texture, strict=True)
    ]
    np.testing.assert_array_equal(*texels)
    other = models[1]
    assert other.geom_matid[other.geom(TABLE_GEOM).id] == other.material(TABLE_GEOM).id
    assert other.mat_texid[other.material(TABLE_GEOM).id, mujoco.mjtTextureRole.mjTEXROLE_RGB] == texture[1]
