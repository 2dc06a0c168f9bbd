"""The gait controller: the trampoline state machine around the virtual robot. No ROS.

`GaitController.tick` is the whole control loop body: take the latest measurements, IMU sample
and state estimate, let the active state command the virtual robot (section 3.3.3) and return
the joint command. `request_gait` switches gaits only along safe transitions (the ``gait/set``
service); `state` reports what the GaitState message carries.

Safe transitions (one step each; a request further along the graph is accepted and walked
through in order, e.g. stand -> jump goes through pronk; "passive" is always accepted):

    passive -> stand            stand up from rest or a collapsed pose
    stand   -> pronk, sit       lower to the pronking stance and jump; sit down
    pronk   -> jump, stand      spread to the directional stance over a few hops; land
    jump    -> pronk            close to the in-place stance over a few hops
    sit     -> stand            stand up again
    stand   -> walk, walk_dual_impedance, walk_zmp    walk from the standing stance (walking)
    walk*   -> stand            finish the step, back to balance

Fall detection (in balance and pronking): roll or pitch beyond the limits, or the base too low
over the feet -> passive damping, with the reason kept as the fault until the next request.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from nabi_model.config_schema import changed, declarations
from nabi_model.errors import ConfigError
from nabi_model.names import GAIT_NAMES, JOINT_NAMES, LEG_NAMES
from nabi_model.robot_interface import (ImuSample, JointCommandArrays, JointMeasurements,
                                        StateEstimate)

from nabi_control.core.config import GaitControllerConfig
from nabi_control.core.states import (FALLS_ALL, FALLS_NONE, Context, PassiveState, Stances,
                                      State)
from nabi_control.core.virtual_robot import VirtualRobot
from nabi_control.core.walking import WALK_GAITS
from nabi_control.core.walking import prepare as prepare_walk

IMU_SILENT_TICKS = 3
"""Ticks in a row with a stale IMU sample before the controller damps (see FallConfig)."""

TRANSITIONS = {
    "passive": ("stand",),
    "stand": ("pronk", "sit") + WALK_GAITS,
    "pronk": ("jump", "stand"),
    "jump": ("pronk",),
    "sit": ("stand",),
    **{walk: ("stand",) for walk in WALK_GAITS},
}
"""Safe one-step gait transitions; "passive" is reachable from everywhere."""


@dataclass
class GaitStatus:
    """What nabi_msgs/GaitState carries. cmd_vel: (linear.x m/s, angular.z rad/s) in use after
    clamping (angular.z zero in the gaits that do not turn); last_event_stamp_s: controller time
    of last_event (nan when none); yaw_rate_rad_s: the body's yaw rate the controller sees (the
    IMU's gyro, else the estimate's), hop_yaw_rate_rad_s: while hopping, the mean yaw rate of
    the last hop (touchdown to touchdown), which the turning follows; nan in the other gaits."""
    gait: str
    phase: str
    last_event: str
    last_event_stamp_s: float
    event_count: int
    cmd_vel: tuple
    fault: bool
    fault_reason: str
    target_gait: str
    yaw_rate_rad_s: float = 0.0
    hop_yaw_rate_rad_s: float = float("nan")


@dataclass
class CmdVelCounts:
    """Control ticks whose cmd_vel was not used as given, over the whole run, per axis
    (linear.x, angular.z): a value that was not finite (used as 0) and one beyond the configured
    limits (clamped to them; with max_yaw_rate_rad_s 0 any angular.z). Counted per tick, as the
    controller sees the command (a message that stays the latest counts at every tick until the
    next one or the timeout). last_given: the command as given at the last tick that changed it
    (None before one did)."""
    nonfinite_linear_x: int = 0
    nonfinite_angular_z: int = 0
    clamped_linear_x: int = 0
    clamped_angular_z: int = 0
    last_given: tuple | None = None

    def finite(self, vx: float, wz: float) -> tuple[float, float]:
        """(vx, wz) with a non-finite value replaced by 0, counted."""
        if math.isfinite(vx) and math.isfinite(wz):
            return vx, wz
        self.last_given = (vx, wz)
        if not math.isfinite(vx):
            self.nonfinite_linear_x += 1
            vx = 0.0
        if not math.isfinite(wz):
            self.nonfinite_angular_z += 1
            wz = 0.0
        return vx, wz

    def clamped(self, vx: float, wz: float, config: GaitControllerConfig) -> tuple[float, float]:
        """(vx, wz) clamped to the configuration's speed and yaw-rate limits, counted."""
        x = min(config.max_forward_speed_m_s, max(-config.max_backward_speed_m_s, vx))
        w = min(config.max_yaw_rate_rad_s, max(-config.max_yaw_rate_rad_s, wz))
        if x != vx or w != wz:
            self.last_given = (vx, wz)
            self.clamped_linear_x += x != vx
            self.clamped_angular_z += w != wz
        return x, w


def _stances(pin_model, kinematics, config: GaitControllerConfig) -> Stances:
    """Foot stances from the model's keyframes (front foot, H = B for a level body)."""
    refs = pin_model.referenceConfigurations

    def foot(name):
        q = np.asarray(refs[name])[7:]
        p = kinematics.p_foot_B(q, LEG_NAMES[0])
        return (float(p[0]), float(p[2]))

    stand = config.balance.stance or foot("stand")
    pronk = config.pronk.nominal_stance or foot("pronk")
    jump = config.jump.nominal_stance or foot("pronk")
    rest = foot("rest")
    rest_q = tuple(float(x) for x in np.asarray(refs["rest"])[7:])
    return Stances(stand=stand, pronk=pronk, jump=jump, rest=rest, rest_q_rad=rest_q)


def shown(name: str, limit: int = 40) -> str:
    """A requested name as it goes into a reply or a log line: quoted, and cut to ``limit``
    characters with its length said (a 100 kB name was echoed whole into the reply and the log)."""
    if len(name) <= limit:
        return repr(name)
    return f"{name[:limit]!r}... ({len(name)} characters)"


def shortest_path(start: str, goal: str) -> list[str] | None:
    """Gaits to go through from start to goal (goal included, start not) along TRANSITIONS."""
    if start == goal:
        return []
    frontier = deque([[start]])
    seen = {start}
    while frontier:
        path = frontier.popleft()
        for nxt in TRANSITIONS.get(path[-1], ()):
            if nxt in seen:
                continue
            if nxt == goal:
                return path[1:] + [nxt]
            seen.add(nxt)
            frontier.append(path + [nxt])
    return None


class GaitController:
    """The trampoline FSM and its virtual robot.

    Args:
        config: all parameters (validated by the dataclasses).
        pin_model: the NABi-2 pinocchio model (free-flyer root); default loaded from the MJCF
            (`nabi_model.model.load_pinocchio`).
    """

    def __init__(self, config: GaitControllerConfig | None = None, pin_model=None):
        from nabi_model.kinematics import LegKinematics
        from nabi_model.model import load_pinocchio

        self.config = config if config is not None else GaitControllerConfig()
        if pin_model is None:
            pin_model = load_pinocchio()
        self.kinematics = LegKinematics(pin_model)
        self.robot = VirtualRobot(self.kinematics, self.config.robot)
        self.stances = _stances(pin_model, self.kinematics, self.config)
        self.ctx = Context(self.config, self.stances, dt_s=self.config.control_period_s)
        self._state: State = PassiveState()
        self._path: list[str] = []
        self._last_now: float | None = None
        self._cmd_vel = (0.0, 0.0)
        self._last_event = ""
        self._last_event_s = float("nan")
        self._event_count = 0
        self._reported_gait = self._state.gait
        self._imu: ImuSample | None = None
        self._imu_silent_ticks = 0
        self.unhealthy_estimate_ticks = 0   # ticks whose estimate was not healthy (speed held at 0)
        self.cmd_vel_counts = CmdVelCounts()  # ticks whose cmd_vel was not finite or was clamped

    def reconfigure(self, config: GaitControllerConfig) -> None:
        """Run the next ticks on `config`: the states, the virtual robot and the command limits
        read their gains and thresholds from it at each tick. Only the fields the schema calls
        tunable may differ from the configuration in effect (nabi_model.config_schema): the
        others were built into the controller (the stances, the model, the preview gains) or
        select what runs; a change to one raises ConfigError naming it. Call between ticks."""
        tunable = {d.name for d in declarations(config) if d.param.tunable}
        fixed = [name for name, _, _ in changed(self.config, config) if name not in tunable]
        if fixed:
            raise ConfigError(fixed[0], "is read-only: it cannot change while the controller runs")
        self.config = config
        self.ctx.config = config
        self.robot.config = config.robot

    # --- requests --------------------------------------------------------------------------------
    def request_gait(self, name: str) -> tuple[bool, str]:
        """Ask for a gait (the gait/set service). Returns (accepted, message)."""
        if name not in GAIT_NAMES:
            return False, f"unknown gait {shown(name)}; gaits are {', '.join(GAIT_NAMES)}"
        current = self._state.gait
        if name == "passive":
            self._path = []
            self._state = PassiveState()
            return True, "passive: damping"
        goal = self._path[-1] if self._path else current
        if name == goal:
            return True, f"already {'in' if not self._path else 'going to'} {name}"
        if current == "passive":
            if name != "stand":
                return False, f"robot is passive: request stand first (asked for {name})"
        path = shortest_path(current, name)
        if path is None:
            return False, f"no safe transition from {current} to {name}"
        self._path = path
        for gait in path:
            self.prepare(gait)  # here, in the request, not in a control tick
        via = f" via {', '.join(path[:-1])}" if len(path) > 1 else ""
        return True, f"{current} -> {name}{via}"

    def prepare(self, name: str) -> None:
        """Build what gait ``name`` needs before it is entered (the OSC model, the ZMP preview
        gains: milliseconds to tens of milliseconds), so that no control tick pays for it.
        `request_gait` calls it; a node that will request a gait from its control loop calls it
        at start-up."""
        if name in WALK_GAITS:
            prepare_walk(name, self.ctx)

    # --- the loop --------------------------------------------------------------------------------
    def tick(self, measurements: JointMeasurements, imu: ImuSample | None,
             estimate: StateEstimate | None, cmd_vel=None, now_s: float | None = None
             ) -> JointCommandArrays:
        """One control tick.

        Args:
            measurements: the latest joint measurements.
            imu: the latest IMU sample, or None to keep the last one (then the estimate's
                attitude if there never was one).
            estimate: the latest state estimate (velocity for directional pronking), or None.
                One that is not ``healthy`` (its estimator's self-check failed) is still used
                for the velocity feedback, the best there is, but no speed is commanded on it:
                cmd_vel counts as zero until it is healthy again (`unhealthy_estimate_ticks`).
            cmd_vel: (linear.x m/s, angular.z rad/s), or None for zero (the node passes None
                when the command is stale). A non-finite value counts as zero; the command is
                clamped to the configured limits; both counted (`cmd_vel_counts`).
            now_s: controller time, s; default the measurements' stamp.

        Returns:
            The joint command for this tick (JOINT_NAMES order).
        """
        now = measurements.stamp_s if now_s is None else float(now_s)
        ctx = self.ctx
        if self._last_now is not None and now > self._last_now:
            ctx.dt_s = min(now - self._last_now, 0.02)
        self._last_now = now
        ctx.now_s = now
        if imu is not None:
            self._imu = imu
        cfg = self.config
        vx, wz = (0.0, 0.0) if cmd_vel is None else (float(cmd_vel[0]), float(cmd_vel[1]))
        vx, wz = self.cmd_vel_counts.finite(vx, wz)
        if estimate is not None and not estimate.healthy:
            vx = wz = 0.0   # no speed on an estimate its own estimator does not trust
            self.unhealthy_estimate_ticks += 1
        vx, wz = self.cmd_vel_counts.clamped(vx, wz, cfg)
        ctx.cmd_vx_m_s = vx
        ctx.cmd_wz_rad_s = wz

        robot = self.robot
        if not (np.all(np.isfinite(measurements.position_rad))
                and np.all(np.isfinite(measurements.velocity_rad_s))):
            self._fault("non-finite joint measurement")
            return JointCommandArrays.damping(len(JOINT_NAMES))
        robot.update(measurements, self._imu, estimate)

        fall = self._fall_reason() or self._imu_silence(measurements.stamp_s)
        if fall is not None:
            self._fault(fall)
        while self._path and self._path[0] == self._state.gait:
            self._path.pop(0)
        ctx.target = self._path[0] if self._path else None
        ctx.events.clear()
        state = self._state
        for _ in range(4):  # the trampoline: bounce to the next state within this tick
            nxt = state.step(robot, ctx)
            if nxt is state:
                break
            robot.clear_command()
            state = nxt
            if state.fault is not None:  # a state gave up (e.g. cannot stand up): drop the plan
                self._path = []
            while self._path and self._path[0] == state.gait:
                self._path.pop(0)
            ctx.target = self._path[0] if self._path else None
        self._state = state
        self._cmd_vel = (vx, self._yaw_rate_in_use(state.gait, wz))
        if state.gait != self._reported_gait:
            self._reported_gait = state.gait
            self._event_count = 0
        for name, stamp in ctx.events:
            self._last_event, self._last_event_s = name, stamp
            self._event_count += 1
        return robot.finish()

    def _yaw_rate_in_use(self, gait: str, wz: float) -> float:
        """The yaw rate gait follows of the (clamped) command
        (GaitControllerConfig.yaw_rate_limit_rad_s)."""
        limit = self.config.yaw_rate_limit_rad_s(gait)
        return min(limit, max(-limit, wz))

    def _fault(self, reason: str) -> None:
        self._state = PassiveState(reason)
        self._path = []

    def _fall_reason(self) -> str | None:
        level = self._state.falls
        if level == FALLS_NONE:
            return None
        r, fall = self.robot, self.config.fall
        if abs(r.roll) > fall.max_roll_rad:
            return f"fall: roll {r.roll:+.2f} rad beyond {fall.max_roll_rad:.2f}"
        if abs(r.pitch) > fall.max_pitch_rad:
            return f"fall: pitch {r.pitch:+.2f} rad beyond {fall.max_pitch_rad:.2f}"
        if level == FALLS_ALL:
            h = r.base_height_above_feet_m()
            if h < fall.min_base_height_m:
                return f"fall: base {h:.2f} m above the feet, below {fall.min_base_height_m:.2f}"
        return None

    def _imu_silence(self, stamp_s: float) -> str | None:
        """The IMU has gone silent (FallConfig.max_imu_age_s): the reason, else None."""
        imu = self._imu
        if imu is None or self._state.falls == FALLS_NONE:
            self._imu_silent_ticks = 0
            return None
        age_s = stamp_s - imu.stamp_s  # (negative after a clock reset: a new sample is due)
        if age_s <= self.config.fall.max_imu_age_s:
            self._imu_silent_ticks = 0
            return None
        self._imu_silent_ticks += 1
        if self._imu_silent_ticks < IMU_SILENT_TICKS:
            return None
        return (f"IMU silent: its newest sample is {age_s * 1e3:.0f} ms older than the joint "
                f"state (limit {self.config.fall.max_imu_age_s * 1e3:.0f} ms)")

    # --- reporting -------------------------------------------------------------------------------
    def state(self) -> GaitStatus:
        s = self._state
        return GaitStatus(gait=s.gait, phase=s.phase, last_event=self._last_event,
                          last_event_stamp_s=self._last_event_s, event_count=self._event_count,
                          cmd_vel=self._cmd_vel, fault=s.fault is not None,
                          fault_reason=s.fault or "",
                          target_gait=self._path[-1] if self._path else s.gait,
                          yaw_rate_rad_s=self.robot.yaw_rate,
                          hop_yaw_rate_rad_s=getattr(s, "hop_yaw_rate", float("nan")))

    @property
    def gait(self) -> str:
        return self._state.gait
