"""Executing a TRAJ.json in the MuJoCo scene: the arm tracks the trajectory, the gripper opens when
the release trigger fires, and the bottle flies until its centre crosses the target plane.

Control. A computed-torque position loop at every physics step (1 kHz; a UR5e's controller runs
at 500 Hz): ``tau = M(q) (qdd_d + Kp e + Kd de) + c(q, qd)``, with ``Kp = w^2``, ``Kd = 2 zeta w``
(default w = 2 pi 8 Hz, zeta = 1: a critically damped 8 Hz servo, about a UR's joint bandwidth),
clipped at the rated joint torques. The reference ``q_d(t)`` is the cubic Hermite interpolant of
the points' positions and velocities, as a streaming (``servoj``) controller would follow them;
after the last point the arm holds it.

Release. As on the real robot: at every control step the *simulated* joint state is compared with
the trigger's joint state (:func:`mimic.robot.trigger.within`); when every joint is within the
tolerance the weld is switched off. The trigger is watched while the trajectory streams (the
URScript's loop); a trajectory that never gets within tolerance keeps the bottle.

Gripper. A real gripper opens some time after its output is switched: :class:`GripperSpec` (default
30 ms, the order of a Robotiq 2F-85's or a pneumatic gripper's opening time, with 5 ms standard
deviation of jitter, seeded). The weld is switched off ``delay + jitter`` after the trigger fires;
``mimic plan --method throw`` fires its trigger ``throw.gripper_delay_s`` early to compensate,
``retime`` / ``exact`` (the paper's trigger) do not.

Landing. After release the bottle flies (gravity + quadratic drag); the landing point is where its
centre crosses the target plane going down, interpolated linearly between the two steps around the
crossing (O(dt^2) error, well below 0.1 mm at 1 kHz). The miss is the horizontal distance of that
point to the target.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mimic.physics import Bottle
from mimic.robot import ur5e
from mimic.robot.arms import get_arm
from mimic.robot.traj_json import TrajFile
from mimic.robot.trigger import within
from mimic.robot_sim.config import ControlSpec, GripperSpec, SceneConfig
from mimic.robot_sim.scene import Scene, SceneSpec, build_scene
from mimic.robot_sim.trajectory import SimulationError, load_trajectory


@dataclass
class ThrowResult:
    """What happened in one simulated throw (robot base frame, metres, seconds)."""

    source: str
    released: bool
    outcome: str  # "plane" (crossed the target plane), "floor", "timeout", "not-released"
    release_time: float | None  # simulated time the gripper opened
    planned_release_time: float | None
    release_joint_error: float | None  # max |q - q_trigger| over joints when it opened (rad)
    release_tool_position: list[float] | None
    release_tool_velocity: list[float] | None  # TCP velocity at release
    release_bottle_velocity: list[float] | None  # bottle centre velocity right after release
    planned_tool_velocity: list[float] | None
    landing_point: list[float] | None  # where the bottle's centre crossed the target plane
    landing_time: float | None
    flight_time: float | None
    target: list[float] | None
    miss_distance: float | None  # horizontal distance landing -> target (m)
    miss_vector: list[float] | None  # landing - target (x, y)
    tracking_rms: list[float]  # per joint, over the trajectory (rad)
    tracking_max: list[float]  # per joint (rad)
    tcp_tracking_max: float  # max distance simulated TCP -> fk(q_desired) (m)
    torque_saturated_steps: int
    duration: float  # trajectory duration (s)
    sim_seconds: float
    wall_seconds: float
    bottle: dict[str, float] = field(default_factory=dict)
    control: dict[str, float] = field(default_factory=dict)
    video: str | None = None
    trigger_time: float | None = None  # when the trigger fired (the gripper output switched)
    gripper: dict[str, float] = field(default_factory=dict)
    #: Per-step arrays (``simulate_throw(record=True)``): t, q, q_ref, tcp, bottle, held.
    #: Left out of the JSON.
    history: dict[str, np.ndarray] | None = field(default=None, repr=False)

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("history")
        out["realtime_factor"] = self.realtime_factor
        out["format"] = "mimic-throw-result"
        out["version"] = 1
        return out


class _Crossing:
    """Watches the bottle's centre for a downward crossing of z = plane_z."""

    def __init__(self, plane_z: float) -> None:
        self.plane_z = plane_z

    def check(
        self, p0: np.ndarray, p1: np.ndarray, t0: float, t1: float
    ) -> tuple[np.ndarray, float] | None:
        if p0[2] > self.plane_z >= p1[2]:
            s = (p0[2] - self.plane_z) / (p0[2] - p1[2])
            point = p0 + s * (p1 - p0)
            point[2] = self.plane_z
            return point, t0 + s * (t1 - t0)
        return None


def simulate_throw(
    traj: dict[str, Any] | str | os.PathLike[str] | TrajFile,
    target: ArrayLike | None = None,
    video: str | os.PathLike[str] | None = None,
    *,
    bottle: Bottle | None = None,
    control: ControlSpec | None = None,
    gripper: GripperSpec | None = None,
    max_flight: float = SceneConfig.model_fields["max_flight_s"].default,
    floor_z: float | None = None,
    video_fps: int = 30,
    video_size: tuple[int, int] = (640, 480),
    record: bool = False,
) -> ThrowResult:
    """Throw the bottle with trajectory ``traj`` (TRAJ.json path or dict) and measure the landing.

    ``target`` (robot frame) defaults to the trajectory's own ``target``; its z is the height of the
    target plane (0 when there is no target at all). ``video`` writes an mp4 rendered offscreen.
    ``record`` keeps per-step arrays in ``result.history`` (for tests and plots). ``gripper``:
    the opening delay and jitter (default :class:`GripperSpec`; ``GripperSpec(0, 0)`` opens at
    the trigger step).
    """
    tr = traj if isinstance(traj, TrajFile) else load_trajectory(traj)
    tgt = tr.target if target is None else np.asarray(target, dtype=np.float64)
    if tgt is not None and (tgt.shape != (3,) or not np.isfinite(tgt).all()):
        raise SimulationError(f"{tr.source}: target must be three finite numbers")
    bottle = bottle or Bottle()
    control = control or ControlSpec()
    gripper = GripperSpec() if gripper is None else gripper
    spec = SceneSpec(
        tool=tr.tool,
        arm=tr.arm,
        bottle=bottle,
        target_z=0.0 if tgt is None else float(tgt[2]),
        target_xy=None if tgt is None else (float(tgt[0]), float(tgt[1])),
        floor_z=floor_z,
    )
    scene = build_scene(spec)
    recorder = None
    if video is not None:
        from mimic.robot_sim.video import VideoRecorder

        path = get_arm(tr.arm).fk(tr.positions, tr.tool)[:, :3, 3]
        recorder = VideoRecorder(
            video, scene, fps=video_fps, size=video_size, target=tgt, points=path
        )
    try:
        return _run(scene, tr, tgt, control, gripper, max_flight, recorder, record)
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise


#: The per-step arrays of ``simulate_throw(record=True)``.
HISTORY_KEYS = ("t", "q", "q_ref", "tcp", "bottle", "held")


@dataclass
class _Reference:
    """The reference the arm tracks on the physics step grid (the cubic Hermite interpolant of
    the points): positions, velocities, accelerations [n + 1, 6], then the last point held."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    end: np.ndarray  # [6] held after the last point

    @property
    def steps(self) -> int:
        """Physics steps until the last point."""
        return len(self.q) - 1


def _reference(tr: TrajFile, dt: float) -> _Reference:
    """The reference of ``tr`` sampled every ``dt``."""
    n_traj = int(np.ceil(tr.duration / dt - 1e-9))
    t_grid = np.minimum(np.arange(n_traj + 1) * dt, tr.duration)
    spline = tr.spline()
    return _Reference(spline(t_grid), spline(t_grid, 1), spline(t_grid, 2), tr.positions[-1])


@dataclass
class _Episode:
    """What has happened so far in one simulated throw."""

    errors: np.ndarray  # [n + 1, 6] joint tracking error per reference step
    tcp: np.ndarray  # [n + 1, 3] simulated TCP per reference step
    delay: float  # the sampled gripper opening delay (s)
    hist: dict[str, list[Any]]
    k: int = 0  # physics steps done
    released: bool = False
    open_at: float | None = None  # when the gripper will be open (trigger + delay)
    trigger_time: float | None = None
    release: dict[str, Any] = field(default_factory=dict)
    outcome: str = "timeout"
    landing_point: np.ndarray | None = None
    landing_time: float | None = None
    saturated: int = 0  # steps with a torque beyond the rated one


class _Servo:
    """The computed-torque position loop (module docstring), clipped at the rated torques."""

    def __init__(self, scene: Scene, control: ControlSpec) -> None:
        self.scene = scene
        self.kp, self.kd = control.kp, control.kd
        self.limits = np.asarray(get_arm(scene.spec.arm).rated_torque)
        self.acc = np.zeros(scene.model.nv)
        self.m_acc = np.zeros(scene.model.nv)

    def apply(self, q: np.ndarray, qd: np.ndarray, ref: tuple[Any, Any, Any]) -> bool:
        """Set the joint torques toward ``ref`` (position, velocity, acceleration) on the
        current state (mj_forward has run: qM, qfrc_bias are current); True when clipped."""
        m, d, arm_v = self.scene.model, self.scene.data, self.scene.arm_dof
        qr, vr, ar = ref
        self.acc[arm_v] = ar + self.kp * (qr - q) + self.kd * (vr - qd)
        mujoco.mj_mulM(m, d, self.m_acc, self.acc)  # block diagonal: arm rows = M_arm @ acc_arm
        tau = self.m_acc[arm_v] + d.qfrc_bias[arm_v]
        d.ctrl[:] = np.clip(tau, -self.limits, self.limits)
        return bool(np.any(np.abs(tau) > self.limits))


def _record(scene: Scene, ep: _Episode, ref: _Reference, q: np.ndarray, t: float) -> None:
    """One step of ``result.history``."""
    d = scene.data
    ep.hist["t"].append(t)
    ep.hist["q"].append(q)
    ep.hist["q_ref"].append(ref.q[min(ep.k, ref.steps)])
    ep.hist["tcp"].append(d.site_xpos[scene.tcp_site].copy())
    ep.hist["bottle"].append(scene.bottle_position())
    ep.hist["held"].append(bool(d.eq_active[scene.grip_eq]))


def _track(
    scene: Scene, ep: _Episode, ref: _Reference, tr: TrajFile, q: np.ndarray, t: float
) -> tuple[Any, Any, Any]:
    """The reference at this step, the tracking error, and the trigger watched while the
    trajectory streams (the URScript's loop); after the last point the arm holds it."""
    k = ep.k
    if k > ref.steps:
        return ref.end, 0.0, 0.0
    ep.errors[k] = q - ref.q[k]
    ep.tcp[k] = scene.data.site_xpos[scene.tcp_site]
    trigger = tr.release.positions
    if ep.open_at is None and trigger is not None and within(q, trigger, tr.release.tolerance):
        ep.trigger_time = float(t)
        ep.open_at = t + ep.delay
    return ref.q[k], ref.qd[k], ref.qdd[k]


def _open_gripper(
    scene: Scene, ep: _Episode, q: np.ndarray, trigger: np.ndarray | None, t: float
) -> None:
    """Switch the weld off once the gripper is open, noting the state at release."""
    if ep.released or ep.open_at is None or t < ep.open_at - 1e-9:
        return
    ep.released = True
    ep.release = {
        "time": float(t),
        "joint_error": float(np.max(np.abs(q - trigger))),
        "tool_position": scene.data.site_xpos[scene.tcp_site].tolist(),
        "tool_velocity": scene.tcp_velocity().tolist(),
    }
    scene.release_bottle()


def _watch_flight(
    scene: Scene, ep: _Episode, crossing: _Crossing, p0: np.ndarray, t0: float
) -> None:
    """After release: the bottle's velocity right after it, then where it crosses the target
    plane going down (or lies on the floor)."""
    if not ep.released or ep.landing_point is not None:
        return
    if "bottle_velocity" not in ep.release:
        ep.release["bottle_velocity"] = scene.bottle_velocity().tolist()
    hit = crossing.check(p0, scene.bottle_position(), t0, scene.data.time)
    if hit is not None:
        ep.landing_point, ep.landing_time = hit[0], hit[1]
        ep.outcome = "plane"
    elif scene.bottle_on_floor():
        ep.landing_point, ep.landing_time = scene.bottle_position(), float(scene.data.time)
        ep.outcome = "floor"


def _done(ep: _Episode, ref: _Reference, tr: TrajFile, max_flight: float, now: float) -> bool:
    """Whether the throw is over: the trajectory finished (tracking stats complete) and the
    bottle never released or landed, or the flight ran out of time."""
    if ep.k > ref.steps:
        if not ep.released and ep.open_at is None:
            ep.outcome = "not-released"
            return True
        if ep.landing_point is not None:
            return True
    return bool(now > max(tr.duration, ep.release.get("time", 0.0)) + max_flight)


def _run(
    scene: Scene,
    tr: TrajFile,
    tgt: np.ndarray | None,
    control: ControlSpec,
    gripper: GripperSpec,
    max_flight: float,
    recorder: Any,
    record: bool,
) -> ThrowResult:
    """Step the scene until the throw is over: track, trigger, release, watch the flight."""
    m, d = scene.model, scene.data
    ref = _reference(tr, m.opt.timestep)
    scene.set_arm(tr.positions[0], tr.velocities[0])
    scene.attach_bottle()
    servo = _Servo(scene, control)
    crossing = _Crossing(scene.spec.target_z)
    n = ref.steps + 1
    hist: dict[str, list[Any]] = {key: [] for key in HISTORY_KEYS}
    ep = _Episode(np.zeros((n, 6)), np.zeros((n, 3)), gripper.sample(), hist)
    if recorder is not None:
        recorder.capture(d)
    wall0 = time.perf_counter()
    while True:
        t = d.time
        q = d.qpos[scene.arm_qpos]
        qd = d.qvel[scene.arm_dof]
        if record:
            _record(scene, ep, ref, q, t)
        target = _track(scene, ep, ref, tr, q, t)
        _open_gripper(scene, ep, q, tr.release.positions, t)
        ep.saturated += servo.apply(q, qd, target)
        scene.apply_drag()
        p0 = scene.bottle_position()
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # state-consistent derived quantities for the next control step
        ep.k += 1
        _watch_flight(scene, ep, crossing, p0, t)
        if recorder is not None:
            recorder.maybe_capture(d)
        if _done(ep, ref, tr, max_flight, d.time):
            break
    wall = time.perf_counter() - wall0
    video_path = None
    if recorder is not None:
        recorder.capture(d)
        video_path = recorder.close()
    return _result(scene, tr, tgt, ref, ep, control, gripper, wall, video_path, record)


def _result(
    scene: Scene,
    tr: TrajFile,
    tgt: np.ndarray | None,
    ref: _Reference,
    ep: _Episode,
    control: ControlSpec,
    gripper: GripperSpec,
    wall: float,
    video_path: str | None,
    record: bool,
) -> ThrowResult:
    """The ThrowResult of a finished episode."""
    q_des_tcp = get_arm(scene.spec.arm).fk(ref.q, scene.spec.tool)[:, :3, 3]
    miss = miss_vec = None
    if ep.landing_point is not None and tgt is not None:
        miss_vec = (ep.landing_point[:2] - tgt[:2]).tolist()
        miss = float(np.hypot(*miss_vec))
    release, landing_time = ep.release, ep.landing_time
    rel_t = release.get("time")
    return ThrowResult(
        source=tr.source,
        released=ep.released,
        outcome=ep.outcome,
        release_time=rel_t,
        planned_release_time=tr.release.open_time,
        release_joint_error=release.get("joint_error"),
        release_tool_position=release.get("tool_position"),
        release_tool_velocity=release.get("tool_velocity"),
        release_bottle_velocity=release.get("bottle_velocity"),
        planned_tool_velocity=(
            None if tr.release.tool_velocity is None else tr.release.tool_velocity.tolist()
        ),
        landing_point=None if ep.landing_point is None else np.asarray(ep.landing_point).tolist(),
        landing_time=None if landing_time is None else float(landing_time),
        flight_time=(
            None if landing_time is None or rel_t is None else float(landing_time - rel_t)
        ),
        target=None if tgt is None else tgt.tolist(),
        miss_distance=miss,
        miss_vector=miss_vec,
        tracking_rms=np.sqrt(np.mean(ep.errors**2, axis=0)).tolist(),
        tracking_max=np.max(np.abs(ep.errors), axis=0).tolist(),
        tcp_tracking_max=float(np.max(np.linalg.norm(ep.tcp - q_des_tcp, axis=1))),
        torque_saturated_steps=ep.saturated,
        duration=tr.duration,
        sim_seconds=float(scene.data.time),
        wall_seconds=wall,
        bottle={
            "mass": scene.spec.bottle.mass,
            "drag_k": scene.spec.bottle.drag_k,
            "terminal_speed": scene.spec.bottle.terminal_speed,
        },
        control={"bandwidth_hz": control.bandwidth_hz, "damping_ratio": control.damping_ratio},
        video=video_path,
        trigger_time=ep.trigger_time,
        gripper={
            "delay_s": gripper.delay_s,
            "jitter_s": gripper.jitter_s,
            "sampled_delay": ep.delay,
        },
        history={key: np.asarray(v) for key, v in ep.hist.items()} if record else None,
    )


def simulate_release(
    position: np.ndarray,
    velocity: np.ndarray,
    plane_z: float = 0.0,
    *,
    bottle: Bottle | None = None,
    max_flight: float = 10.0,
) -> tuple[np.ndarray | None, float | None]:
    """Free flight of the bottle alone (no arm): where/when its centre crosses z = ``plane_z``.

    Same scene, integrator and drag as :func:`simulate_throw`, so it checks the ballistics in
    isolation. Returns ``(None, None)`` if the plane is not crossed within ``max_flight``.
    """
    spec = SceneSpec(bottle=bottle or Bottle(), target_z=plane_z)
    scene = build_scene(spec)
    scene.set_arm(np.asarray(ur5e.HOME))
    scene.place_bottle(np.asarray(position, float), np.asarray(velocity, float))
    crossing = _Crossing(plane_z)
    m, d = scene.model, scene.data
    d.ctrl[:] = 0.0
    while d.time < max_flight:
        scene.apply_drag()
        p0, t0 = scene.bottle_position(), d.time
        mujoco.mj_step(m, d)
        hit = crossing.check(p0, scene.bottle_position(), t0, d.time)
        if hit is not None:
            return hit
    return None, None
