<!--
NABi-2 (Non-Anthropomorphic Biped, version 2): the one robot model that MuJoCo and pinocchio both
load (STYLE.md 7). Everything else in the stack (link lengths, masses, stances) is derived from
this file by name; nothing is copied out of it by hand.

The robot only, as mujoco_menagerie lays a robot out: its bodies, joints, actuators, sensors,
keyframes, default classes and the physics options its contacts are tuned to (the 2 kHz step:
the foot solref below is counted in physics steps). pinocchio (nabi_model.model.load_pinocchio)
and the URDF generator load this file; MuJoCo (nabi_model.model.load_mujoco, the simulator)
loads scene.xml beside it, which includes this file and adds the world: the floor (a mocap body
the simulator tilts), the light and the floor's texture.

Facts from the dissertation (Table 3.1, 3.2, section 3.3.1): 11 kg, 0.85 m tall, two legs in the
sagittal plane (front leg at +x, back leg at -x of base_link), each leg hip yaw (z), hip pitch (y),
knee (y), point foot, no ankle; all six 670 g BEAR actuators at the hip; knee driven by a 1:1 belt
inside the femur, double shin so the knee turns continuously; carbon-fibre femur and tibia, the
legs about 20 % of the total mass; BEAR 10:1, 32 N m peak, 10 N m continuous, 31.4 rad/s.

MODELLING ASSUMPTIONS (the dissertation gives no link lengths or inertias)
Frames: base_link at the body centre (IMU site), x toward the front leg, y left, z up (REP-103).
All joint angles zero = legs hanging straight down. Signs follow the right-hand rule about
the joint axis: positive hip pitch or knee swings the foot toward -x, positive hip yaw turns the
leg counter-clockwise seen from above. In the stances the knees bend outward (front knee toward
+x), so front hip pitch < 0 < front knee and the back leg mirrors it.

Lengths (m)
  femur = tibia = 0.350 (hip pitch axis to knee axis, knee axis to foot centre). Equal lengths
    make the foot workspace in the leg plane a full disc of radius 0.70 m about the hip (inner
    radius |femur - tibia| = 0), so the continuous knee can fold the tibia right back past the
    hip, and all three stances below fit the same links without a singular or out-of-reach pose.
  hip point (hip yaw and hip pitch axes intersect there) at x = +/-0.150, z = -0.080 in
    base_link: the hips sit at the two end faces of the body (the body box ends at x = +/-0.130)
    so the femurs can swing up outboard of the body, 2 cm above the body's underside.
  body box 0.26 x 0.16 x 0.20 (holds the six actuators, two 4S LiPo packs, NUC, cooling loop);
    its top is 0.100 above base_link.
  foot: capsule across y, radius 0.020, half length 0.030 (0.10 m wide overall). The foot site
    (the point foot of section 3.4.1) is the capsule centre; the foot touches the ground 0.020
    below it. The 0.06 m long contact line makes the robot passively roll-stable up to about
    atan(0.03 / 0.73) = 2.4 deg when standing, just past the 2 deg where the roll controller
    (section 3.4.1) takes over.
Height: standing (keyframe "stand") with the base at z = 0.750, the body top is at
  0.750 + 0.100 = 0.850 m (Table 3.1). The hips are then 0.670 m up, 0.650 m above the foot
  centres: with 0.70 m of leg that leaves a knee bend of about 40 deg, enough to avoid the
  straight-leg singularity while keeping the standing knee torque small (below).

Masses (kg), exactly 11.000 in total
  base_link 8.800: six BEAR actuators 6 x 0.670 = 4.020 (hip pitch and knee actuators coaxial on
    each hip axis, hip yaw actuator above each hip point), and 4.780 of batteries (2 x 0.33),
    NUC, cooling pump, radiator and fan, IMU, electronics, aluminium frame and covers, modelled
    as a uniform 0.26 x 0.16 x 0.20 box raised 0.045 so the body centre of mass is at base_link.
    The hip pitch and knee actuators are lumped into the body although physically they ride on
    the hip yaw stage; with hip yaw limited to +/-0.5 rad this only under-states the hip yaw
    inertia.
  per leg 1.100 (legs 2 x 1.100 = 2.200 = 20.0 % of 11 kg, section 3.3.1):
    hip yaw yoke 0.150 (aluminium bracket, box 0.06 x 0.06 x 0.04)
    femur 0.600: hip clamp and pulley 0.20 at 0.02 from the hip, rectangular carbon tube
      40 x 30 mm 0.25 (uniform), knee pulley, tensioner and clamp 0.15 at 0.33 -> COM 0.162
      from the hip
    tibia 0.350: knee hub and pulley 0.15 at 0.02, double carbon shin 0.12 (uniform), foot 0.08
      at 0.35 -> COM 0.149 from the knee
  Inertias are those of these parts (solid cylinders, boxes, parallel-axis theorem) about each
  body's centre of mass, rounded to 4 significant digits; inertiafromgeom is off so the geoms
  only carry shape.

Actuation
  One torque motor per joint, named like the joint, ctrl = joint torque in N m, ctrlrange
    +/-32 N m (BEAR peak). The BEAR modes (torque / velocity / position / current limits) are
    implemented by the simulator on top of this.
  armature 0.007 kg m^2: reflected rotor inertia of the 10:1 BEAR, J_rotor * N^2 with
    J_rotor ~ 7e-5 kg m^2 (a ~0.1 kg magnet and back-iron ring at ~25 mm radius plus hub in the
    ~90 mm diameter module). The knee belt is 1:1 so the same value applies at the knee; strictly
    the knee rotor (fixed in the body) couples to the tibia's angle relative to the body, which
    this diagonal armature approximates.
  damping 0.02 N m s/rad: small viscous friction of a back-drivable low-ratio gearbox.
Joint limits
  hip yaw +/-0.5 rad (turning only, section 3.2); hip pitch +/-3.05 rad (the femur may swing up
  to nearly vertical on either side, used by "rest"); knee continuous (double shin), no limit.
Contacts
  Only robot-vs-floor contacts (robot geoms contype 1 conaffinity 0, floor contype 0
  conaffinity 1 in scene.xml): no self-collision, the legs being in one plane by design. Friction 1 with
  elliptic cones; foot contacts stiffer than MuJoCo's default (solref time constant 4 ms = 8
  physics steps) so the feet sink well under a millimetre when standing.

Keyframes (qpos = base x y z, quaternion w x y z, then the six joints in JOINT_NAMES order),
solved with nabi_model.kinematics.LegKinematics.inverse_kinematics_B so that every foot centre is
exactly one foot radius above the floor
  stand: base 0.750 up (body top at 0.850), level; feet at x = +/-0.240 (0.09 outboard of the
    hips), knees bent outward (front knee toward +x): hip pitch -/+0.4932, knee +/-0.7112 rad.
    0.09 balances the static hip and knee torques: about 3.9 N m and 4.0 N m, well inside the
    10 N m continuous rating.
  pronk: the lowered, spread stance of section 5.4.1: femur 15 deg below horizontal, tibia
    vertical (hip pitch -/+1.3090, knee +/-1.3090 rad); base 0.5406 up, feet at x = +/-0.488.
    Static hip torque about 16 N m (the femur is a 0.34 m lever under half the weight): above
    the 10 N m continuous rating but half the 32 N m peak, as the dissertation's stance implies;
    it is held only in the stance phases of a jump.
  rest: sitting on the ground, legs folded: body underside on the floor (base 0.100 up), femur
    raised 78.5 deg above horizontal outboard, tibia folded back down (hip pitch -/+2.9402, knee
    +/-2.7389 rad), foot centre on the floor 0.14 outboard of the hip (a knees-up, inverted-V
    leg). Stand-up starts here: lifting the body off the floor from this pose takes about 7 N m
    at the hips and 3.7 N m at the knees.
-->
<mujoco model="nabi2">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <!-- 2 kHz physics; implicitfast integrates joint damping implicitly -->
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" impratio="1"/>

  <default>
    <default class="nabi2">
      <!-- actuatorfrcrange: the same 32 N m peak as the motors, so that pinocchio's
           effortLimit carries it too -->
      <joint type="hinge" axis="0 1 0" damping="0.02" armature="0.007" actuatorfrcrange="-32 32"/>
      <geom contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001" rgba="0.2 0.2 0.22 1"/>
      <site group="4" size="0.01" rgba="1 0.3 0.1 1"/>
      <default class="hip_yaw">
        <joint axis="0 0 1" range="-0.5 0.5"/>
      </default>
      <default class="hip_pitch">
        <joint range="-3.05 3.05"/>
      </default>
      <default class="knee">
        <!-- continuous: no range -->
        <joint limited="false"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="femur">
        <geom type="box" size="0.02 0.015 0.175" pos="0 0 -0.175" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="tibia">
        <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.35" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="foot">
        <geom type="capsule" size="0.02" fromto="0 -0.03 -0.35 0 0.03 -0.35" priority="1"
              friction="1 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2"
              rgba="0.8 0.4 0.1 1"/>
      </default>
    </default>
    <default class="bear">
      <motor ctrlrange="-32 32"/>
    </default>
  </default>

  <custom>
    <!-- BEAR no-load speed (Table 3.2: 300 rpm): the joints' velocity limit in the URDF generated
         from this file (nabi_model.urdf); the robot's actuators are held to the same figure by
         src/nabi_hw/config/hardware.yaml max_velocity_rad_s (a test checks they agree) -->
    <numeric name="max_joint_velocity_rad_s" data="31.4"/>
  </custom>

  <worldbody>
    <body name="base_link" pos="0 0 0.75" childclass="nabi2">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="8.8" diaginertia="0.06157 0.1639 0.1365"/>
      <geom name="body" type="box" size="0.13 0.08 0.1" rgba="0.75 0.75 0.78 1"/>
      <site name="imu" pos="0 0 0"/>
      <!-- BEAR modules, shape only (their mass is in the inertial above) -->
      <geom class="visual" type="cylinder" size="0.045 0.03" pos="0.15 0.045 -0.08" zaxis="0 1 0" rgba="0.15 0.3 0.6 1"/>
      <geom class="visual" type="cylinder" size="0.045 0.03" pos="0.15 -0.045 -0.08" zaxis="0 1 0" rgba="0.15 0.3 0.6 1"/>
      <geom class="visual" type="cylinder" size="0.045 0.03" pos="-0.15 0.045 -0.08" zaxis="0 1 0" rgba="0.15 0.3 0.6 1"/>
      <geom class="visual" type="cylinder" size="0.045 0.03" pos="-0.15 -0.045 -0.08" zaxis="0 1 0" rgba="0.15 0.3 0.6 1"/>

      <body name="front_hip" pos="0.15 0 -0.08">
        <joint name="front_hip_yaw" class="hip_yaw"/>
        <inertial pos="0 0 0" mass="0.15" diaginertia="6.5e-05 6.5e-05 9e-05"/>
        <geom class="visual" type="box" size="0.03 0.03 0.02"/>
        <body name="front_femur">
          <joint name="front_hip_pitch" class="hip_pitch"/>
          <inertial pos="0 0 -0.16208" mass="0.6" diaginertia="0.01098 0.01100 0.0001533"/>
          <geom class="femur"/>
          <body name="front_tibia" pos="0 0 -0.35">
            <joint name="front_knee" class="knee"/>
            <inertial pos="0 0 -0.14857" mass="0.35" diaginertia="0.007189 0.007101 0.0001583"/>
            <geom class="tibia"/>
            <geom name="front_foot" class="foot"/>
            <!-- explicit pos: pinocchio does not take site positions from default classes -->
            <site name="front_foot" pos="0 0 -0.35"/>
          </body>
        </body>
      </body>

      <body name="back_hip" pos="-0.15 0 -0.08">
        <joint name="back_hip_yaw" class="hip_yaw"/>
        <inertial pos="0 0 0" mass="0.15" diaginertia="6.5e-05 6.5e-05 9e-05"/>
        <geom class="visual" type="box" size="0.03 0.03 0.02"/>
        <body name="back_femur">
          <joint name="back_hip_pitch" class="hip_pitch"/>
          <inertial pos="0 0 -0.16208" mass="0.6" diaginertia="0.01098 0.01100 0.0001533"/>
          <geom class="femur"/>
          <body name="back_tibia" pos="0 0 -0.35">
            <joint name="back_knee" class="knee"/>
            <inertial pos="0 0 -0.14857" mass="0.35" diaginertia="0.007189 0.007101 0.0001583"/>
            <geom class="tibia"/>
            <geom name="back_foot" class="foot"/>
            <!-- explicit pos: pinocchio does not take site positions from default classes -->
            <site name="back_foot" pos="0 0 -0.35"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="front_hip_yaw" joint="front_hip_yaw" class="bear"/>
    <motor name="front_hip_pitch" joint="front_hip_pitch" class="bear"/>
    <motor name="front_knee" joint="front_knee" class="bear"/>
    <motor name="back_hip_yaw" joint="back_hip_yaw" class="bear"/>
    <motor name="back_hip_pitch" joint="back_hip_pitch" class="bear"/>
    <motor name="back_knee" joint="back_knee" class="bear"/>
  </actuator>

  <sensor>
    <!-- VN-100 at the body centre: orientation (w x y z, site to world), rate and specific force in
         the imu site frame -->
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <!-- per joint: angle (rad), rate (rad/s), actuator torque at the joint (N m) -->
    <jointpos name="front_hip_yaw_pos" joint="front_hip_yaw"/>
    <jointpos name="front_hip_pitch_pos" joint="front_hip_pitch"/>
    <jointpos name="front_knee_pos" joint="front_knee"/>
    <jointpos name="back_hip_yaw_pos" joint="back_hip_yaw"/>
    <jointpos name="back_hip_pitch_pos" joint="back_hip_pitch"/>
    <jointpos name="back_knee_pos" joint="back_knee"/>
    <jointvel name="front_hip_yaw_vel" joint="front_hip_yaw"/>
    <jointvel name="front_hip_pitch_vel" joint="front_hip_pitch"/>
    <jointvel name="front_knee_vel" joint="front_knee"/>
    <jointvel name="back_hip_yaw_vel" joint="back_hip_yaw"/>
    <jointvel name="back_hip_pitch_vel" joint="back_hip_pitch"/>
    <jointvel name="back_knee_vel" joint="back_knee"/>
    <jointactuatorfrc name="front_hip_yaw_torque" joint="front_hip_yaw"/>
    <jointactuatorfrc name="front_hip_pitch_torque" joint="front_hip_pitch"/>
    <jointactuatorfrc name="front_knee_torque" joint="front_knee"/>
    <jointactuatorfrc name="back_hip_yaw_torque" joint="back_hip_yaw"/>
    <jointactuatorfrc name="back_hip_pitch_torque" joint="back_hip_pitch"/>
    <jointactuatorfrc name="back_knee_torque" joint="back_knee"/>
  </sensor>

  <keyframe>
    <key name="stand" qpos="0 0 0.75 1 0 0 0  0 -0.493208268 0.711243062  0 0.493208268 -0.711243062"/>
    <key name="pronk" qpos="0 0 0.5405867 1 0 0 0  0 -1.30899694 1.30899694  0 1.30899694 -1.30899694"/>
    <key name="rest" qpos="0 0 0.1 1 0 0 0  0 -2.94023473 2.73887681  0 2.94023473 -2.73887681"/>
  </keyframe>
</mujoco>
