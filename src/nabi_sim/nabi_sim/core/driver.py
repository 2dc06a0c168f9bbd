"""The simulated robot behind the shared driver interface (nabi_model.robot_interface.RobotDriver),
the same one the BEAR chain backend (nabi_hw.bear_backend.BearChainBackend) implements for one
limb chain on the robot: start, read, apply -> applied, damp, error, stop. `sim_node` drives the
physics through it, so the simulator and the hardware managers hand their commands to the same
kind of object; the stepping (one control period per `step`) is the simulator's own.
No ROS here.
"""
from __future__ import annotations

from nabi_model.robot_interface import MODE_DAMPING, JointCommandArrays, JointMeasurements

from nabi_sim.core.simulation import Simulation, SimulationError


class SimulatedRobot:
    """All six joints of the simulated robot (JOINT_NAMES order).

    apply(command) latches a command that has been through make_safe (the caller's last step, as
    in the managers) and returns what the actuators execute: damped joints as MODE_DAMPING with
    zero values, every other joint as commanded (the simulator's actuators have no current
    clamp below their peak torque, which the torque-speed line bounds per step). A physics
    divergence is this driver's fault (error()) until reset().
    """

    def __init__(self, sim: Simulation):
        self.sim = sim
        self._fault: str | None = None

    def start(self) -> None:
        self.damp()

    def read(self) -> JointMeasurements:
        return self.sim.joint_measurements()

    def apply(self, command: JointCommandArrays) -> JointCommandArrays:
        if self._fault is not None:
            command = JointCommandArrays.damping()
        self.sim.set_command(command)
        damped = command.mode == MODE_DAMPING
        if damped.any():
            applied = command.copy()
            for column in (applied.position_rad, applied.velocity_rad_s, applied.effort_nm,
                           applied.kp_nm_per_rad, applied.kd_nm_s_per_rad):
                column[damped] = 0.0
        else:
            applied = command
        return applied

    def step(self) -> None:
        """One control period of physics; a divergence is reset to the keyframe in damping and
        becomes this driver's fault."""
        try:
            self.sim.step()
        except SimulationError as exc:
            self._fault = str(exc)
            self.sim.reset(self.sim.keyframe, self.sim.seed)
            self.apply(JointCommandArrays.damping())
            raise

    def damp(self) -> None:
        self.apply(JointCommandArrays.damping())

    def error(self) -> str | None:
        return self._fault

    def reset(self, keyframe: str | None = None, seed: int | None = None) -> None:
        """The experiment's reset (not a driver operation of the robot): clears the fault."""
        self.sim.reset(keyframe, seed)
        self._fault = None
        self.damp()

    def stop(self) -> None:
        self.damp()

