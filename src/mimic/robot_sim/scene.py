"""The MuJoCo throwing scene, built as MJCF text from the arm's published parameters.

The arm is ``SceneSpec.arm`` (:mod:`mimic.robot.arms`, the UR5e by default; the numbers below are
the UR5e's, another arm brings its own DH table, masses, centres of mass and rated torques).

Kinematics. Every link body sits at the DH frame of its joint: body ``i`` is placed in body
``i-1`` by the constant part of ``A_{i-1} = Rz(q) Tz(d) Tx(a) Rx(alpha)``, i.e. position
``(a, 0, d)`` and rotation ``Rx(alpha)``, and its hinge turns about its local z. So MuJoCo's
flange frame equals ``mimic.robot.ur5e.fk(q)`` (tested < 1e-6 m; ~1e-15 m in practice).

Dynamics. Link masses and centres of mass are Universal Robots' published values
(``ur5e.LINK_MASSES``, ``ur5e.LINK_COMS``). UR does not publish inertia tensors; each link's is
approximated by a solid cylinder of the link's size about its centre of mass
(:data:`LINK_CYLINDERS`, the same kind of approximation as the ``ur_description`` URDF). A
gripper (default 0.925 kg, a Robotiq 2F-85) is fixed to the flange; the tool centre point (TCP)
is the trajectory's tool offset. Joints are torque driven with the UR5e's rated torques
(150 N m on base, shoulder and elbow, 28 N m on the wrists); :mod:`mimic.robot_sim.execute` closes a
computed-torque position loop on them. Joint friction and the gears' reflected rotor inertia
(armature) are not published and not modelled.

Bottle. A free body: an empty PET bottle (25 g, 0.07 m diameter, 0.25 m long, inertia of a thin
cylindrical shell) whose centre sits at the TCP, held by a weld equality constraint (``grip``) that
is switched off (``eq_active``) when the release trigger fires. It collides only with the floor.
Air drag is the force ``-m k |v| v`` of :class:`mimic.physics.Bottle` (the project's one bottle
model) at its centre of mass (``xfrc_applied``) every physics step, orientation independent (a
thrown bottle tumbles); MuJoCo's ellipsoid fluid model is not used: it makes drag and lift depend
on the attitude with coefficients nobody has measured for a tumbling bottle, and it cannot be
checked against a closed-form model.

Planes. The target plane (z = target height) is drawn, not collided with; the floor lies below it
(by default 0.3 m lower) so that the bottle's centre always crosses the target plane before it
can touch anything, and the crossing point is the landing point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from mimic.physics import GRAVITY, Bottle
from mimic.robot import ur5e
from mimic.robot.arms import UR5E, Arm, get_arm
from mimic.robot_sim.config import SceneConfig

_SCENE = SceneConfig.model_fields  # the scene's defaults live in its config model

#: Rated joint torques of a UR5e (N m): size-3 joints (base, shoulder, elbow), size-1 wrists.
TORQUE_LIMITS: tuple[float, ...] = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)

#: Cylinder approximation of each link for its inertia: (radius m, length m, axis in the link's
#: body frame). Links 2 and 3 are the upper arm and forearm tubes (axis along the DH ``a``); the
#: others are motor housings along their joint axis.
LINK_CYLINDERS: tuple[tuple[float, float, str], ...] = (
    (0.060, 0.150, "z"),
    (0.054, 0.425, "x"),
    (0.040, 0.392, "x"),
    (0.045, 0.120, "z"),
    (0.045, 0.120, "z"),
    (0.040, 0.040, "z"),
)

#: The gripper's inertia: a solid cylinder (radius, length in m) along the tool axis, roughly the
#: size of a Robotiq 2F-85.
GRIPPER_CYLINDER: tuple[float, float] = (0.0375, 0.14)


@dataclass(frozen=True)
class SceneSpec:
    """Everything that shapes the scene. Robot frame = world frame, base at the origin. The
    defaults are :class:`mimic.robot_sim.config.SceneConfig`'s."""

    tool: np.ndarray = field(default_factory=lambda: np.eye(4))  # flange -> TCP
    gripper_mass: float = _SCENE["gripper_mass_kg"].default  # kg (Robotiq 2F-85)
    bottle: Bottle = field(default_factory=Bottle)
    target_z: float = 0.0  # height of the target plane (robot frame)
    target_xy: tuple[float, float] | None = None  # drawn as a marker when given
    floor_z: float | None = None  # None: SceneConfig.floor_below_target_m below the target plane
    timestep: float = _SCENE["timestep_s"].default  # s; controller and trigger run every step
    arm: str = "ur5e"  # mimic.robot.arms: DH, masses, centres of mass, rated torques

    @property
    def floor_height(self) -> float:
        drop = _SCENE["floor_below_target_m"].default
        return self.target_z - drop if self.floor_z is None else float(self.floor_z)


def _vec(v: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def _quat_wxyz(r: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return np.array([w, x, y, z])


def _cylinder_inertia(mass: float, radius: float, length: float, axis: str) -> np.ndarray:
    axial = 0.5 * mass * radius**2
    trans = mass * (3 * radius**2 + length**2) / 12
    return np.array([axial if a == axis else trans for a in "xyz"])


def _link_constant(i: int, arm: Arm = UR5E) -> tuple[np.ndarray, np.ndarray]:
    """Constant part of the DH transform of link ``i`` (0-based): ``Tz(d) Tx(a) Rx(alpha)``."""
    a, d, alpha = arm.dh_a[i], arm.dh_d[i], arm.dh_alpha[i]
    ca, sa = np.cos(alpha), np.sin(alpha)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return np.array([a, 0.0, d]), rot


def _link_bodies(model: Arm) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The arm's nested bodies link1..link6 (opening tags and contents), each at the DH frame of
    its joint; and the flange's position and rotation in link6."""
    # the UR5e's inertia cylinders, scaled by the arm's size for another arm (UR publishes no
    # inertia tensors for the e-Series; an approximation like the ur_description URDFs')
    k = 1.0 if model.name == "ur5e" else model.size
    cylinders = [(r * k, length * k, axis) for r, length, axis in LINK_CYLINDERS]
    lines: list[str] = []
    pos, rot = np.zeros(3), np.eye(3)
    for i in range(6):
        ind = "  " * (i + 2)
        lines.append(
            f'{ind}<body name="link{i + 1}" pos="{_vec(pos)}" quat="{_vec(_quat_wxyz(rot))}">'
        )
        cpos, crot = _link_constant(i, model)
        com = crot @ np.asarray(model.link_coms[i]) + cpos
        r, length, axis = cylinders[i]
        inertia = _cylinder_inertia(model.link_masses[i], r, length, axis)
        lines.append(
            f'{ind}  <inertial pos="{_vec(com)}" mass="{model.link_masses[i]}" '
            f'diaginertia="{_vec(inertia)}"/>'
        )
        lines.append(f'{ind}  <joint name="{model.joint_names[i]}" type="hinge" axis="0 0 1"/>')
        lines.append(
            f'{ind}  <geom class="arm" type="cylinder" size="{r} {min(length, 0.15) / 2}"/>'
        )
        if np.linalg.norm(cpos) > 1e-9:
            lines.append(
                f'{ind}  <geom class="arm" type="capsule" fromto="0 0 0 {_vec(cpos)}" '
                f'size="{0.8 * r}"/>'
            )
        pos, rot = cpos, crot
    return lines, pos, rot


def _flange_and_gripper(spec: SceneSpec, pos: np.ndarray, rot: np.ndarray, ind: str) -> list[str]:
    """The flange body (at ``pos``, ``rot`` in link6) with the gripper at the tool offset and
    the TCP site."""
    tool = np.asarray(spec.tool, dtype=np.float64)
    half = max(np.linalg.norm(tool[:3, 3]) / 2, 0.02)
    inertia = _vec(_cylinder_inertia(spec.gripper_mass, *GRIPPER_CYLINDER, "z"))
    return [
        f'{ind}<body name="flange" pos="{_vec(pos)}" quat="{_vec(_quat_wxyz(rot))}">',
        f'{ind}  <site name="flange" size="0.01" rgba="0 0 1 1"/>',
        f'{ind}  <body name="gripper" pos="{_vec(tool[:3, 3])}" '
        f'quat="{_vec(_quat_wxyz(tool[:3, :3]))}">',
        f'{ind}    <inertial pos="{_vec(-tool[:3, :3].T @ tool[:3, 3] / 2)}" '
        f'mass="{spec.gripper_mass}" '
        f'diaginertia="{inertia}"/>',
        f'{ind}    <geom class="arm" type="capsule" fromto="0 0 0 '
        f'{_vec(-tool[:3, :3].T @ tool[:3, 3])}" size="0.03" rgba="0.2 0.2 0.2 1"/>'
        if half > 0.02
        else f'{ind}    <geom class="arm" type="sphere" size="0.03" rgba="0.2 0.2 0.2 1"/>',
        f'{ind}    <site name="tcp" size="0.012" rgba="1 0 0 1"/>',
        f"{ind}  </body>",
        f"{ind}</body>",
    ]


def _arm_xml(spec: SceneSpec, model: Arm) -> str:
    """The arm's body tree, flange and gripper included, as worldbody MJCF."""
    lines, pos, rot = _link_bodies(model)
    lines += _flange_and_gripper(spec, pos, rot, "  " * (6 + 2))
    lines += ["  " * (d + 1) + "</body>" for d in range(6, 0, -1)]
    return "\n".join(lines)


def _target_marker(spec: SceneSpec) -> str:
    """A disc on the target plane at the target, or nothing without a target."""
    if spec.target_xy is None:
        return ""
    return (
        f'    <site name="target" type="cylinder" pos="{_vec(spec.target_xy)} '
        f'{spec.target_z + 0.001:.6g}" size="0.1 0.001" rgba="1 0.1 0.1 0.6"/>'
    )


def build_mjcf(spec: SceneSpec) -> str:
    """MJCF text of the scene described by ``spec``: floor, target plane and marker, the arm
    with its gripper, the free bottle welded to it, one motor per joint."""
    bottle = spec.bottle
    model = get_arm(spec.arm)
    arm = _arm_xml(spec, model)
    actuators = "\n".join(
        f'    <motor name="{n}" joint="{n}" ctrlrange="{-t} {t}" ctrllimited="true"/>'
        for n, t in zip(model.joint_names, model.rated_torque, strict=True)
    )
    marker = _target_marker(spec)
    return f"""<mujoco model="mimic-{model.name}-throw">
  <compiler angle="radian" inertiafromgeom="auto"/>
  <option timestep="{spec.timestep}" integrator="RK4" gravity="0 0 {-GRAVITY}"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <default>
    <default class="arm"><geom contype="0" conaffinity="0" rgba="0.55 0.6 0.65 1"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".35 .4 .45"
             width="300" height="300"/>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.1 0.12 0.15"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 {spec.floor_height:.6g}" size="8 8 0.1"
          material="grid" contype="1" conaffinity="1"/>
    <geom name="target_plane" type="box" pos="0 0 {spec.target_z:.6g}" size="6 6 0.0005"
          contype="0" conaffinity="0" rgba="0.2 0.6 1 0.15"/>
    <geom name="pedestal" type="cylinder" pos="0 0 {spec.floor_height / 2:.6g}"
          size="0.08 {max(abs(spec.floor_height) / 2, 0.01):.6g}" class="arm"/>
{marker}
{arm}
    <body name="bottle" pos="0 0 -5">
      <freejoint name="bottle"/>
      <inertial pos="0 0 0" mass="{bottle.mass}" diaginertia="{_vec(bottle.inertia())}"/>
      <geom name="bottle" type="cylinder" size="{bottle.radius} {bottle.length / 2}"
            zaxis="1 0 0" contype="1" conaffinity="1" rgba="0.35 0.8 1 1" mass="0"/>
    </body>
  </worldbody>
  <equality>
    <weld name="grip" body1="gripper" body2="bottle" relpose="0 0 0 1 0 0 0"
          solref="0.004 1"/>
  </equality>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


@dataclass
class Scene:
    """A compiled scene with the indices the executor needs."""

    spec: SceneSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    arm_qpos: np.ndarray  # qpos addresses of the 6 arm joints
    arm_dof: np.ndarray  # dof addresses of the 6 arm joints
    bottle_body: int
    bottle_qpos: int  # first qpos address of the bottle's free joint
    bottle_dof: int
    bottle_geom: int
    floor_geom: int
    tcp_site: int
    flange_site: int
    grip_eq: int

    def set_arm(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Put the arm at ``q`` (and velocity ``qd``) and recompute positions."""
        self.data.qpos[self.arm_qpos] = q
        self.data.qvel[self.arm_dof] = 0.0 if qd is None else qd
        mujoco.mj_forward(self.model, self.data)

    def attach_bottle(self) -> None:
        """Place the bottle exactly at the gripper, at rest relative to it, and weld it there."""
        mujoco.mj_forward(self.model, self.data)
        gid = self.model.body("gripper").id
        a = self.bottle_qpos
        self.data.qpos[a : a + 3] = self.data.xpos[gid]
        self.data.qpos[a + 3 : a + 7] = self.data.xquat[gid]
        self.data.qvel[self.bottle_dof : self.bottle_dof + 6] = 0.0
        self.data.eq_active[self.grip_eq] = 1
        mujoco.mj_forward(self.model, self.data)

    def release_bottle(self) -> None:
        """Open the gripper: the weld stops acting from the next step on."""
        self.data.eq_active[self.grip_eq] = 0

    def place_bottle(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Free flight from ``position`` with ``velocity`` (no arm involved)."""
        self.release_bottle()
        a = self.bottle_qpos
        self.data.qpos[a : a + 3] = position
        self.data.qpos[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qvel[self.bottle_dof : self.bottle_dof + 3] = velocity
        self.data.qvel[self.bottle_dof + 3 : self.bottle_dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def bottle_position(self) -> np.ndarray:
        a = self.bottle_qpos
        return self.data.qpos[a : a + 3].copy()

    def bottle_velocity(self) -> np.ndarray:
        """Linear velocity of the bottle's centre (world frame; free-joint qvel is world-linear)."""
        b = self.bottle_dof
        return self.data.qvel[b : b + 3].copy()

    def tcp_velocity(self) -> np.ndarray:
        """Linear velocity of the TCP site in the world (robot) frame."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.tcp_site, vel, 0
        )
        return vel[3:].copy()

    def apply_drag(self) -> None:
        """Quadratic air drag on the bottle's centre of mass for the coming step."""
        k = self.spec.bottle.drag_k
        force = np.zeros(3)
        if k:
            v = self.bottle_velocity()
            force = -self.spec.bottle.mass * k * np.linalg.norm(v) * v
        self.data.xfrc_applied[self.bottle_body, :3] = force

    def bottle_on_floor(self) -> bool:
        """Whether the bottle touches the floor now."""
        n = self.data.ncon
        if n == 0:
            return False
        pairs = np.sort(self.data.contact.geom[:n], axis=1)
        want = sorted((self.bottle_geom, self.floor_geom))
        return bool(np.any((pairs[:, 0] == want[0]) & (pairs[:, 1] == want[1])))


def build_scene(spec: SceneSpec | None = None) -> Scene:
    """Compile the scene; the arm starts at ``ur5e.HOME`` with the bottle welded to the gripper."""
    spec = spec or SceneSpec()
    model = mujoco.MjModel.from_xml_string(build_mjcf(spec))
    data = mujoco.MjData(model)
    joints = [model.joint(n) for n in get_arm(spec.arm).joint_names]
    bottle_joint = model.joint("bottle")
    scene = Scene(
        spec=spec,
        model=model,
        data=data,
        arm_qpos=np.array([int(j.qposadr[0]) for j in joints]),
        arm_dof=np.array([int(j.dofadr[0]) for j in joints]),
        bottle_body=model.body("bottle").id,
        bottle_qpos=int(bottle_joint.qposadr[0]),
        bottle_dof=int(bottle_joint.dofadr[0]),
        bottle_geom=model.geom("bottle").id,
        floor_geom=model.geom("floor").id,
        tcp_site=model.site("tcp").id,
        flange_site=model.site("flange").id,
        grip_eq=model.equality("grip").id,
    )
    scene.set_arm(np.asarray(ur5e.HOME))
    scene.attach_bottle()
    return scene
