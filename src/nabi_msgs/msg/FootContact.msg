# Contact state of the feet, one entry per foot ("front", "back").
std_msgs/Header header
string[] name               # foot names: "front", "back"
bool[] in_contact           # contact decision (after hysteresis)
float64[] probability       # confidence in contact, 0..1 (1.0 or 0.0 where the source is binary)
float64[] normal_force_n    # normal ground-reaction force [N] (estimated from joint torques,
                            # or true in simulation); NaN where unknown
string source               # "proprioception", "gait", "ground_truth"
