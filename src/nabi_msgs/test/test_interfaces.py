"""The generated interfaces: fields, constants that mirror the BEAR registers, serialisation."""
from nabi_testing import require

rclpy_serialization = require("rclpy.serialization")
from nabi_msgs.msg import ActuatorStatus, EstimatorStatus, FootContact, GaitState, JointCommand  # noqa: E402
from nabi_msgs.srv import ApplyPush, ResetSim, SetGait, SetGroundTilt  # noqa: E402


def test_set_gait_is_exactly_the_fixed_contract():
    # robot.md: request `string gait`; response `bool success`, `string message`.
    assert SetGait.Request.get_fields_and_field_types() == {"gait": "string"}
    assert SetGait.Response.get_fields_and_field_types() == {"success": "boolean", "message": "string"}


def test_joint_command_modes_are_the_bear_mode_register_values():
    # protocols.md config register 0x01: 0 torque, 1 velocity, 2 position, 3 direct force.
    assert (JointCommand.MODE_TORQUE, JointCommand.MODE_VELOCITY, JointCommand.MODE_POSITION,
            JointCommand.MODE_IMPEDANCE) == (0, 1, 2, 3)
    assert JointCommand.MODE_DAMPING not in (0, 1, 2, 3)


def test_actuator_status_constants_are_the_bear_status_values():
    # torque_enable status register 0x00 and the error byte bits (bit 7 stripped).
    assert (ActuatorStatus.TORQUE_OFF, ActuatorStatus.TORQUE_ON, ActuatorStatus.TORQUE_CRITICAL_ERROR,
            ActuatorStatus.TORQUE_DAMPING) == (0, 1, 2, 3)
    bits = [ActuatorStatus.WARN_COMMUNICATION, ActuatorStatus.WARN_OVERHEAT,
            ActuatorStatus.ERR_ABSOLUTE_POSITION, ActuatorStatus.ERR_WATCHDOG_OR_ESTOP,
            ActuatorStatus.ERR_JOINT_LIMIT, ActuatorStatus.ERR_HARDWARE, ActuatorStatus.ERR_INITIALIZATION]
    assert bits == [1 << i for i in range(7)]


def test_every_numeric_field_names_its_unit():
    units = ("_rad", "_rad_s", "_nm", "_nm_per_rad", "_nm_s_per_rad", "_a", "_v", "_c", "_m", "_m_s",
             "_n", "_s", "_us", "_bits")
    unitless = {"mode", "torque_enable", "probability", "nis", "event_count", "reset_count", "seed",
                "mean_nis_per_dof", "ground_rejected_count"}
    for cls in (JointCommand, ActuatorStatus, FootContact, GaitState, EstimatorStatus,
                ApplyPush.Request, SetGroundTilt.Request, ResetSim.Request):
        for field, kind in cls.get_fields_and_field_types().items():
            primitive = "/" not in kind
            if primitive and any(t in kind for t in ("double", "float", "int")) and field not in unitless:
                assert field.endswith(units), f"{cls.__name__}.{field} ({kind}) has no unit in its name"


def test_joint_command_round_trips_through_cdr():
    msg = JointCommand(name=["front_knee", "back_knee"], mode=[3, 0], position_rad=[0.5, 0.0],
                       velocity_rad_s=[0.0, 0.0], effort_nm=[1.25, -2.5], kp_nm_per_rad=[40.0, 0.0],
                       kd_nm_s_per_rad=[1.0, 0.0])
    msg.header.stamp.sec = 12
    data = rclpy_serialization.serialize_message(msg)
    back = rclpy_serialization.deserialize_message(data, JointCommand)
    assert back.name == msg.name and list(back.mode) == [3, 0]
    assert list(back.effort_nm) == [1.25, -2.5] and back.header.stamp.sec == 12


def test_python_mode_constants_match_the_message():
    from nabi_model import robot_interface as ri
    assert (ri.MODE_TORQUE, ri.MODE_VELOCITY, ri.MODE_POSITION, ri.MODE_IMPEDANCE, ri.MODE_DAMPING) == (
        JointCommand.MODE_TORQUE, JointCommand.MODE_VELOCITY, JointCommand.MODE_POSITION,
        JointCommand.MODE_IMPEDANCE, JointCommand.MODE_DAMPING)
