"""Robot descriptions: the iiwa's MJCF against its DH table and the simulator, the bias in the physics of
both arms, the scripted reacher on the iiwa, and ``Robot.from_mjcf`` refusing bad input."""

from __future__ import annotations

import re
import typing
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import tyro
from finite_differences import central_difference
from test_train import tiny

from psrab.bias import RedundantActionBias
from psrab.envs import BatchedArmEnv, make_task
from psrab.envs.registration import env_id
from psrab.envs.scripted import JacobianReacher
from psrab.integrations.published_arms import published_arm
from psrab.robot import IIWA14, PANDA, ROBOTS, Robot, get_robot
from psrab.robot.kinematics import ArmKinematics
from psrab.run.config import RobotName, TrainConfig, preset
from psrab.run.env_from_config import make_env
from psrab.run.evaluate import evaluate_run
from psrab.run.policy import Policy
from psrab.run.train import train

IIWA_MODEL = IIWA14.load_model()
IIWA_DATA = mujoco.MjData(IIWA_MODEL)
IIWA_KINEMATICS = ArmKinematics(IIWA_MODEL, IIWA14)
IIWA_DH = [(0.36, -np.pi / 2), (0, np.pi / 2), (0.42, np.pi / 2), (0, -np.pi / 2), (0.40, -np.pi / 2)]
IIWA_DH += [(0, np.pi / 2), (0.126, 0)]
"""(d, alpha) of docs/robots/iiwa14.md's standard DH table (a = 0, no joint offsets)."""
IIWA_TOOL = 0.1
"""The pointer tool: the tip lies 0.1 m beyond the flange along its z axis."""


def iiwa_dh_tip(q: np.ndarray) -> np.ndarray:
    """Tip position from the standard DH chain T_i = RotZ(q_i) TransZ(d_i) RotX(alpha_i), written out apart
    from the model."""
    transform = np.eye(4)
    for (d, alpha), theta in zip(IIWA_DH, q, strict=True):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        transform = transform @ np.array(
            [[ct, -st * ca, st * sa, 0.0], [st, ct * ca, -ct * sa, 0.0], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
        )
    return transform[:3, 3] + IIWA_TOOL * transform[:3, 2]


def iiwa_simulator_tip(q: np.ndarray) -> np.ndarray:
    IIWA_DATA.qpos[:7] = q
    mujoco.mj_kinematics(IIWA_MODEL, IIWA_DATA)
    return IIWA_DATA.site(IIWA14.tip_site).xpos.copy()


def test_iiwa_tip_follows_the_dh_table_over_random_poses():
    poses = np.random.default_rng(0).uniform(IIWA14.q_min, IIWA14.q_max, (300, 7))
    errors = [np.linalg.norm(iiwa_simulator_tip(q) - iiwa_dh_tip(q)) for q in poses]
    print(f"iiwa tip, MuJoCo vs DH chain over 300 poses: max error {max(errors) * 1e3:.2e} mm")
    assert max(errors) < 1e-4  # 0.1 mm
    np.testing.assert_allclose(iiwa_simulator_tip(np.zeros(7)), [0, 0, 0.36 + 0.42 + 0.40 + 0.126 + 0.1], atol=1e-12)


def test_iiwa_jacobian_matches_finite_differences_of_the_simulator():
    worst = 0.0
    for q in np.random.default_rng(1).uniform(IIWA14.q_min, IIWA14.q_max, (50, 7)):
        tip, jacobian = IIWA_KINEMATICS.tip_jacobian(q)
        np.testing.assert_allclose(tip, iiwa_simulator_tip(q), atol=1e-12)
        worst = max(worst, np.max(np.abs(jacobian - central_difference(iiwa_simulator_tip, q))))
    print(f"iiwa J_v vs central differences over 50 poses: max entry error {worst:.1e} m/rad")
    assert worst < 1e-8


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_zero_action_with_the_bias_keeps_the_tip_while_l1_falls(robot):
    """From varied postures (5 random unbiased steps first), 40 zero-action steps with the L1 bias."""
    env = RedundantActionBias(gym.make(env_id("reach", robot)), "reference")
    size = env.action_space.shape[0]
    worst_drift, worst_drop = 0.0, 1.0
    for seed in range(5):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(5):  # unbiased random joint velocities, the gripper (if any) open
            action = rng.uniform(-0.5, 0.5, size)
            action[7:] = -1.0
            env.env.step(action)
        sim = env.unwrapped.sim
        start_tip, start_l1 = sim.tip[0].copy(), env.objective(sim.arm_q[0])[0]
        drift = 0.0
        for _ in range(40):
            _, _, _, _, info = env.step(np.zeros(size))
            drift = max(drift, np.linalg.norm(info["tip_position"] - start_tip))
        worst_drift = max(worst_drift, drift)
        worst_drop = min(worst_drop, 1 - info["secondary_loss"] / start_l1)
    print(f"{robot}: over 5 episodes max tip drift {worst_drift * 1e3:.2f} mm, smallest L1 drop {worst_drop:.0%}")
    assert worst_drift < 0.02
    assert worst_drop > 0.2


def test_jacobian_reacher_solves_iiwa_reach():
    env = BatchedArmEnv("reach", 100, nthread=2, robot="iiwa14")
    try:
        env.reset(seed=0)
        controller, success = JacobianReacher(), np.zeros(100, dtype=bool)
        for _ in range(env.task.episode_steps):
            actions = controller(env)
            assert actions.shape == (100, 7) and np.max(np.abs(actions)) <= 1
            _, _, _, _, info = env.step(actions)
            success |= info["is_success"]
            assert not np.any(info["sim_unstable"])
    finally:
        env.close()
    print(f"JacobianReacher on iiwa reach: success {success.mean():.2f} over 100 episodes")
    assert success.mean() >= 0.95


def test_iiwa_spaces_and_the_refused_pick_and_lift():
    env = gym.make("psrab/IiwaReach-v0")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == obs.shape == (24,) and env.action_space.shape == (7,)
    part = env.unwrapped.sim.observation_layout
    assert list(part) == ["q", "qd", "tau", "target"]  # no gripper terms
    np.testing.assert_allclose(obs[part["q"]] * IIWA14.observation_q_scale, IIWA14.start_pose, atol=1e-6)
    np.testing.assert_allclose(obs[part["target"]], env.unwrapped.sim.layout["target"][0], rtol=1e-6)
    with pytest.raises(ValueError, match="action must have shape \\(7,\\) \\(7 joint velocities\\)"):
        env.step(np.zeros(8))
    with pytest.raises(ValueError, match="pick-and-lift needs a robot with a gripper; iiwa14 has none"):
        make_task("pick-and-lift", "iiwa14")
    with pytest.raises(ValueError, match="iiwa14 cannot do 'pick-and-lift'"):
        env_id("pick-and-lift", "iiwa14")
    with pytest.raises(ValueError, match="robot 'iiwa14' cannot do task 'pick-and-lift'"):
        TrainConfig(task="pick-and-lift", robot="iiwa14")
    with pytest.raises(ValueError, match="unknown robot 'ur5'"):
        get_robot("ur5")
    assert set(typing.get_args(RobotName)) == set(ROBOTS)  # the CLI's choices are the shipped robots


def test_a_run_on_the_iiwa_from_the_command_line_options():
    config = tyro.cli(TrainConfig, default=preset("quick", "td3", "reach"), args=["--robot", "iiwa14"])
    assert config.robot == "iiwa14" and config.name == "td3-iiwa14-reach-none-seed0"
    np.testing.assert_array_equal(config.reference_pose, IIWA14.upright_pose)
    env = make_env(tyro.cli(TrainConfig, default=config, args=["--bias.objective", "reference"]), 2)
    obs, _ = env.reset(seed=0)
    _, _, _, _, infos = env.step(np.zeros((2, 7)))
    assert obs.shape == (2, 24) and infos["bias"].shape == (2, 7)
    env.close()


# -- a user's own arm ---------------------------------------------------------------------------------
FIVE_LINK_ARM = """
<mujoco model="five_link">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>
  <default><joint armature="0.1" damping="0.1"/><geom type="capsule" size="0.04" contype="2" conaffinity="1"/></default>
  <worldbody>
    <body name="base"><geom name="base" fromto="0 0 0 0 0 0.1" size="0.06"/>
      <body name="l1" pos="0 0 0.1" gravcomp="1"><joint name="a" range="-3 3"/><geom fromto="0 0 0 0 0 0.3"/>
        <body name="l2" pos="0 0 0.3" gravcomp="1"><joint name="b" axis="0 1 0" range="-2 2"/>
          <geom fromto="0 0 0 0 0 0.3"/>
          <body name="l3" pos="0 0 0.3" gravcomp="1"><joint name="c" range="-3 3"/><geom fromto="0 0 0 0 0 0.1"/>
            <body name="l4" pos="0 0 0.1" gravcomp="1"><joint name="d" axis="0 1 0" range="-2.5 2.5"/>
              <geom fromto="0 0 0 0 0 0.25"/>
              <body name="l5" pos="0 0 0.25" gravcomp="1"><joint name="e" axis="0 1 0" range="-2 2"/>
                <geom fromto="0 0 0 0 0 0.1"/><site name="tcp" pos="0 0 0.12"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity joint="a" kv="40"/><velocity joint="b" kv="40"/><velocity joint="c" kv="10"/>
    <velocity joint="d" kv="10"/><velocity joint="e" kv="5"/>
  </actuator>
</mujoco>
"""
FIVE_LINK_KWARGS = {
    "qd_max": [2.0] * 5,
    "tau_max": [50.0, 50.0, 20.0, 20.0, 10.0],
    "start_pose": [0.0, 0.6, 0.0, 1.2, 0.6],
    "upright_pose": [0.5, 0.6, -0.5, 1.2, 0.6],
}


@pytest.fixture
def five_link_file(tmp_path: Path) -> Path:
    path = tmp_path / "five_link.xml"
    path.write_text(FIVE_LINK_ARM)
    return path


def test_a_users_arm_gets_the_tasks_and_the_bias(five_link_file):
    arm = Robot.from_mjcf(five_link_file, ["a", "b", "c", "d", "e"], "tcp", **FIVE_LINK_KWARGS)
    assert arm.name == "five_link" and arm.base_body == "base" and arm.gripper is None
    assert arm.link_geoms == ("base",) and arm.arm_contact_bodies == ("l1", "l2", "l3", "l4", "l5")
    np.testing.assert_array_equal(arm.q_max, [3, 2, 3, 2.5, 2])  # read from the MJCF's ranges
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0", robot=arm), "reference")
    obs, info = env.reset(seed=0)
    assert obs.shape == (5 * 3 + 3,) and env.action_space.shape == (5,)
    start_tip, start_loss = info["tip_position"], info["secondary_loss"]
    for _ in range(20):
        _, _, _, _, info = env.step(np.zeros(5))
    assert info["secondary_loss"] < 0.5 * start_loss
    assert np.linalg.norm(info["tip_position"] - start_tip) < 0.02
    assert JacobianReacher()(env).shape == (5,)


def test_from_mjcf_refuses_bad_descriptions(five_link_file):
    joints = ["a", "b", "c", "d", "e"]

    def refused(message: str, *args, **changes):
        with pytest.raises(ValueError, match=message):
            Robot.from_mjcf(five_link_file, *(args or (joints, "tcp")), **{**FIVE_LINK_KWARGS, **changes})

    refused(r"no site 'gripper_tip'; its sites are \['tcp'\]", joints, "gripper_tip")
    refused(r"no joint 'f'; its joints are \['a', 'b', 'c', 'd', 'e'\]", [*joints[:4], "f"], "tcp")
    refused(r"at least 4 arm joints .*got 3: \['a', 'b', 'c'\]", joints[:3], "tcp")
    refused(r"arm joint 'b': limits \[1.0, -1.0\] rad are inverted", q_min=[-3, 1, -3, -2, -2], q_max=[3, -1, 3, 2, 2])
    refused(r"q_max must hold 5 values .*got shape \(4,\)", q_min=[-1] * 5, q_max=[1] * 4)
    refused(r"qd_max must be > 0 for every joint, got 0.0 for joint 2", qd_max=[2, 2, 0, 2, 2])
    refused(r"start_pose: b = 2.5000 rad is outside its limits \[-2.0000, 2.0000\]", start_pose=[0, 2.5, 0, 0, 0])
    refused(r"q_min must be finite", q_min=[-3, np.nan, -3, -2, -2], q_max=[3] * 5)
    refused(r"no body 'hand'; its bodies are \['world', 'base', 'l1'", arm_contact_bodies=["l2", "hand"])
    unlimited = five_link_file.with_name("unlimited.xml")
    unlimited.write_text(FIVE_LINK_ARM.replace(' range="-2.5 2.5"', ""))
    with pytest.raises(ValueError, match="arm joint 'd' has no range in the MJCF"):
        Robot.from_mjcf(unlimited, joints, "tcp", **FIVE_LINK_KWARGS)
    no_servo = five_link_file.with_name("no_servo.xml")
    no_servo.write_text(FIVE_LINK_ARM.replace('<velocity joint="e" kv="5"/>', ""))
    with pytest.raises(ValueError, match="arm joint 'e' needs exactly one <velocity> actuator, the model has 0"):
        Robot.from_mjcf(no_servo, joints, "tcp", **FIVE_LINK_KWARGS)
    with pytest.raises(FileNotFoundError, match="no MJCF file at"):
        Robot.from_mjcf(five_link_file.with_name("missing.xml"), joints, "tcp", **FIVE_LINK_KWARGS)


def test_the_panda_description_is_the_published_one():
    model = PANDA.load_model()
    joints = [model.joint(name).id for name in PANDA.arm_joints]
    np.testing.assert_array_equal(model.jnt_range[joints].T, [PANDA.q_min, PANDA.q_max])
    assert PANDA.action_size == 8 and PANDA.observation_size == 24
    np.testing.assert_array_equal(PANDA.qd_max, [2.175] * 4 + [2.61] * 3)


def test_a_tiny_td3_run_trains_and_evaluates_on_the_iiwa(tmp_path):
    run_dir = train(tiny("td3", tmp_path, robot="iiwa14"), show_progress=False)
    assert run_dir.name == "td3-iiwa14-reach-reference-seed0"
    policy, _ = Policy.load(run_dir / "policy.npz")
    assert policy(np.zeros(24, np.float32)).shape == (7,)
    metrics = evaluate_run(run_dir, episodes=4)
    assert 0 <= metrics["success_rate"] <= 1 and np.isfinite(metrics["l1"])


# -- a published arm's MJCF: velocity servos and a tip site put in by psrab -----------------------------------------
def iiwa_with_motors(tmp_path: Path) -> Path:
    """iiwa14.xml as a published model would ship it: a torque <motor> per joint, no gravity compensation, the
    default (Euler) integrator."""
    text = IIWA14.mjcf.read_text()
    text = re.sub(r'<velocity name="(joint\d)" joint="joint\d" kv="[\d.]+"/>', r'<motor name="\1" joint="\1"/>', text)
    text = text.replace(' actuatorgravcomp="true"', "").replace(' gravcomp="1"', "")
    text = text.replace(' integrator="implicitfast"', "")
    path = tmp_path / "iiwa14_motors.xml"
    path.write_text(text)
    return path


def iiwa_from(path: Path, **options) -> Robot:
    fields = ("qd_max", "tau_max", "start_pose", "upright_pose")
    return Robot.from_mjcf(path, IIWA14.arm_joints, "tip", **{f: getattr(IIWA14, f) for f in fields}, **options)


def test_velocity_servos_replace_a_models_motors_with_the_iiwas_servos(tmp_path):
    motors = iiwa_with_motors(tmp_path)
    with pytest.raises(ValueError, match=r"joint1' must be a <velocity> servo.*velocity_servos=True"):
        iiwa_from(motors)
    arm = iiwa_from(motors, velocity_servos=True)
    model, ours = arm.load_model(), IIWA_MODEL
    servos = [model.actuator(joint).id for joint in arm.arm_joints]
    kv, iiwa_kv = model.actuator_gainprm[servos, 0], ours.actuator_gainprm[:7, 0]
    print(f"gains from M_ii / 8 ms: {np.round(kv, 1)} N m s/rad; iiwa14.xml's: {iiwa_kv}")
    np.testing.assert_allclose(kv, iiwa_kv, rtol=0.03)  # iiwa14.xml's gains are these, rounded
    np.testing.assert_array_equal(model.actuator_biasprm[servos, 2], -kv)
    assert model.nu == 7 and np.all(model.jnt_actgravcomp[:7]) and np.all(model.body_gravcomp[1:9] == 1)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert motors.read_text().count("<motor") == 7  # the file itself is left as it was
    env = BatchedArmEnv("reach", 20, robot=arm)
    env.reset(seed=0)
    start = env.sim.tip.copy()
    for _ in range(10):  # zero actions: the servos hold the arm against gravity
        env.step(np.zeros((20, 7)))
    sag = np.max(np.linalg.norm(env.sim.tip - start, axis=1))
    success = np.zeros(20, dtype=bool)
    for _ in range(env.task.episode_steps):
        _, _, _, _, info = env.step(JacobianReacher()(env))
        success |= info["is_success"]
    env.close()
    print(f"iiwa from motors: tip sag over 10 zero-action steps {sag * 1e3:.3f} mm, reach success {success.mean():.2f}")
    assert sag < 1e-3 and success.mean() >= 0.95


def test_a_tip_site_added_at_a_body_is_the_models_own(five_link_file):
    joints = ["a", "b", "c", "d", "e"]
    own = Robot.from_mjcf(five_link_file, joints, "tcp", **FIVE_LINK_KWARGS)
    bare = five_link_file.with_name("bare.xml")
    bare.write_text(FIVE_LINK_ARM.replace('<site name="tcp" pos="0 0 0.12"/>', ""))
    added = Robot.from_mjcf(bare, joints, "tcp", tip_body="l5", tip_offset=(0, 0, 0.12), **FIVE_LINK_KWARGS)
    poses = np.random.default_rng(2).uniform(own.q_min, own.q_max, (20, 5))

    def tips(robot: Robot) -> np.ndarray:
        kinematics = ArmKinematics(robot.load_model(), robot)
        return np.array([kinematics.tip_jacobian(q)[0] for q in poses])

    np.testing.assert_allclose(tips(added), tips(own), atol=1e-12)
    with pytest.raises(ValueError, match=r"tip_body: the model has no body 'hand'; its bodies are \['world', 'base'"):
        Robot.from_mjcf(bare, joints, "tcp", tip_body="hand", **FIVE_LINK_KWARGS)
    with pytest.raises(ValueError, match="already has a site 'tcp': name it as tip_site without tip_body"):
        Robot.from_mjcf(five_link_file, joints, "tcp", tip_body="l5", **FIVE_LINK_KWARGS)
    with pytest.raises(ValueError, match=r"tip_offset must be 3 finite values .*got \(0, 0\)"):
        Robot.from_mjcf(bare, joints, "tcp", tip_body="l5", tip_offset=(0, 0), **FIVE_LINK_KWARGS)


def test_a_servo_outweighs_its_joints_damping_and_friction(five_link_file):
    """A light joint with its own damping and dry friction still gets the commanded speed (the gain's floor)."""
    motors = five_link_file.with_name("five_link_motors.xml")
    text = re.sub(r'<velocity joint="(\w)" kv="[\d.]+"/>', r'<motor joint="\1"/>', FIVE_LINK_ARM)
    motors.write_text(
        text.replace('axis="0 1 0" range="-2 2"/>', 'axis="0 1 0" range="-2 2" damping="2" frictionloss="0.5"/>')
    )
    arm = Robot.from_mjcf(motors, ["a", "b", "c", "d", "e"], "tcp", velocity_servos=True, **FIVE_LINK_KWARGS)
    model = arm.load_model()
    assert model.actuator_gainprm[model.actuator("e").id, 0] == pytest.approx(100 * (2 + 0.5 / 0.1))
    env = BatchedArmEnv("reach", 1, robot=arm)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([[0.0, 0.0, 0.0, 0.0, 0.1]]))  # 0.1 rad/s on joint e
    delivered = env.sim.qvel[0, env.sim.arm_dof_adr[4]] / 0.1
    env.close()
    print(f"joint e (damping 2 N m s/rad, friction 0.5 N m): {delivered:.1%} of the commanded speed")
    assert delivered > 0.98


FIVE_LINK_MOTORS = re.sub(r'<velocity joint="(\w)" kv="[\d.]+"/>', r'<motor joint="\1"/>', FIVE_LINK_ARM)
"""The five-link arm with a torque <motor> on each joint, for ``velocity_servos``."""


def with_default_actuator(text: str, default: str) -> str:
    """``text`` (an MJCF) with ``default`` (an actuator element) in its top-level default class."""
    return text.replace("<default>", f"<default>{default}", 1)


def compiled_arrays(robot: Robot) -> dict[str, np.ndarray]:
    """Every array of the robot's compiled model on the table, by name."""
    model = robot.load_model()
    arrays = {name: getattr(model, name) for name in dir(model) if not name.startswith("_")}
    return {name: value for name, value in arrays.items() if isinstance(value, np.ndarray)}


@pytest.mark.parametrize(
    "default",
    [
        '<motor gear="50" ctrlrange="-1 1" ctrllimited="true"/>',  # a common idiom: a unit command is 50 N m
        '<general gear="2" dyntype="filter" dynprm="0.5" forcerange="-0.01 0.01" forcelimited="true" damping="3"'
        ' armature="0.2" nsample="3"/>',
    ],
)
def test_velocity_servos_take_nothing_from_the_models_default_class(five_link_file, default):
    """The servos of a model whose top-level default class sets actuator attributes are those of the same model
    without them, and deliver a commanded 0.1 rad/s on every joint."""
    joints = ["a", "b", "c", "d", "e"]
    plain = five_link_file.with_name("plain.xml")
    plain.write_text(FIVE_LINK_MOTORS)
    defaulted = five_link_file.with_name("defaulted.xml")
    defaulted.write_text(with_default_actuator(FIVE_LINK_MOTORS, default))
    arm = Robot.from_mjcf(defaulted, joints, "tcp", velocity_servos=True, **FIVE_LINK_KWARGS)
    ours = Robot.from_mjcf(plain, joints, "tcp", velocity_servos=True, **FIVE_LINK_KWARGS)
    arrays, expected = compiled_arrays(arm), compiled_arrays(ours)
    assert arrays.keys() == expected.keys()
    for name, values in expected.items():
        np.testing.assert_array_equal(arrays[name], values, err_msg=name)
    env = BatchedArmEnv("reach", 1, robot=arm)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.full((1, 5), 0.1))  # 0.1 rad/s on every joint
    delivered = env.sim.qvel[0, env.sim.arm_dof_adr] / 0.1
    env.close()
    print(f"default {default}: the servos deliver {np.round(delivered, 4)} of a commanded 0.1 rad/s")
    assert np.all(np.abs(delivered - 1) < 0.03)


@pytest.mark.parametrize(
    ("default", "message"),
    [
        ('<velocity gear="50"/>', r"arm joint 'a' moves at 2.0% of a commanded 0.1 rad/s"),
        # the command clipped to half, and the servo's steady state against the damping: 0.5 kv / (kv + d) = 0.499
        ('<velocity ctrlrange="-0.05 0.05" ctrllimited="true"/>', r"arm joint 'a' moves at 49.9% of a commanded 0.1"),
    ],
)
def test_from_mjcf_refuses_actuators_that_do_not_deliver_the_commanded_speed(five_link_file, default, message):
    """The model's own <velocity> actuators, mis-scaled by its default class: measured in the physics, refused."""
    geared = five_link_file.with_name("geared.xml")
    geared.write_text(with_default_actuator(FIVE_LINK_ARM, default))
    with pytest.raises(ValueError, match=message + ".*must deliver the commanded joint velocity"):
        Robot.from_mjcf(geared, ["a", "b", "c", "d", "e"], "tcp", **FIVE_LINK_KWARGS)


def test_a_published_arm_is_refused_by_an_unknown_name_or_a_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"unknown published arm 'baxter'; choose one of \['jaco', 'kinova3', 'saw"):
        published_arm("baxter")
    with pytest.raises(FileNotFoundError, match=r"no MJCF file at .*ur5e/robot\.xml"):
        published_arm("ur5e", assets=tmp_path)
