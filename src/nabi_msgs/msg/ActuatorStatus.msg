# Status of a set of BEAR actuators (or their simulated stand-ins), one entry per joint.
# All arrays have the length of `name`.
uint8 TORQUE_OFF=0          # torque_enable values, as the BEAR status register reports them
uint8 TORQUE_ON=1
uint8 TORQUE_CRITICAL_ERROR=2
uint8 TORQUE_DAMPING=3      # hardware damping / e-stop

# Bits of error_bits and warning_bits, as the BEAR error byte reports them (bit 7 stripped)
uint32 WARN_COMMUNICATION=1
uint32 WARN_OVERHEAT=2
uint32 ERR_ABSOLUTE_POSITION=4
uint32 ERR_WATCHDOG_OR_ESTOP=8
uint32 ERR_JOINT_LIMIT=16
uint32 ERR_HARDWARE=32
uint32 ERR_INITIALIZATION=64

std_msgs/Header header
string[] name                   # joint names
uint8[] torque_enable           # TORQUE_*
uint8[] mode                    # JointCommand.MODE_* being executed
float64[] current_a             # present q-axis current iq [A]
float64[] torque_nm             # torque applied, iq * K_T after saturation [N m]
float64[] bus_voltage_v         # input voltage [V]
float64[] winding_temperature_c     # [deg C]
float64[] powerstage_temperature_c  # [deg C]
float64[] ic_temperature_c          # [deg C]
uint32[] error_bits             # ERR_* bits from the last reply
uint32[] warning_bits           # WARN_* bits from the last reply
