<!--
  A floating two-finger parallel gripper with INSPIRE-ROBOTS EG2-4C proportions.
  Loads alone (python -m mujoco.viewer --mjcf=scenes_xml/gripper.xml) and is included by every scene.

  Frame: the body "gripper" has its origin at the tool centre point (TCP), 10 mm above the
  fingertips, half-way between the pads. Its local -z axis is the approach direction (fingers
  point down at zero rotation); the fingers open along local +-y.

  Degrees of freedom (8), all position-controlled, identically in MuJoCo C and MJX (plain ctrl):
    gripper_x, gripper_y, gripper_z : world-aligned slides of the TCP [m]
    gripper_yaw, gripper_pitch, gripper_roll : hinges about the TCP, applied in that order in
        one body, i.e. intrinsic z-y-x Euler angles [rad]
    finger_left, finger_right : each pad's distance from the centre plane [m], 0 (closed) to
        0.035 (open): 70 mm maximum opening, the EG2-4C stroke.
  Gravity compensation (gravcomp=1) holds the gripper up like an arm would; the position gains
  then only fight contact forces.

  Gains (dt = 4 ms, explicit damping since eulerdamp is off):
    slides: kp 2000 N/m, damping 60 N s/m on a 0.43 kg moving mass: omega*dt = 0.27,
            damping*dt/m = 0.56; a 1 kg load sags 5 mm. Force capped at 100 N.
    hinges: kp 30 N m/rad, damping 1 N m s/rad, armature 0.005 kg m^2 (damping*dt/armature 0.8).
    fingers: kp 600 N/m, damping 8 N s/m, armature 0.01 kg; force capped at 25 N per finger,
            about the EG2-4C's rated grip. Targets go below 0 (ctrlrange -0.045): a grasp
            drives them to -0.045 (sim/primitives.py FINGER_SQUEEZE), so held objects of any
            thickness are pressed with the full 25 N. The joint range stops pads that close on
            nothing at 0, up to its stiffened soft limit (solreflimit 0.008 s, solimplimit
            0.95-0.99): 0.7 mm past it under 25 N (MuJoCo's default limit let them 9.4 mm past).
  Dimensions (metres):
    pads 20 mm wide (x) x 12 mm thick (y) x 75 mm long (z): long enough that the fingertips reach
    the table around an object 60 mm tall while the palm stays clear of it;
    palm 60 x 100 x 40 mm, so the palm covers the fingers at full opening.
  Pads have friction 1.2 (rubber pads); MuJoCo takes the larger of the two geoms' frictions.
  Contacts are stiffer than the default (solref time constant 8 ms, as for objects): see scene.py.
-->
<mujoco model="gripper">
  <compiler angle="radian" autolimits="true"/>
  <!-- The scenes' timestep (common.xml), so the gripper alone moves as it does in a scene. -->
  <option timestep="0.004"/>
  <default>
    <default class="gripper">
      <geom type="box" contype="4" conaffinity="1" condim="3" friction="1.2 0.005 0.0001" solref="0.008 1"
            rgba="0.15 0.16 0.18 1"/>
      <default class="gripper_slide">
        <joint type="slide" damping="60" armature="0" limited="false"/>
        <position kp="2000" forcerange="-100 100"/>
      </default>
      <default class="gripper_hinge">
        <joint type="hinge" damping="1" armature="0.005" limited="false"/>
        <position kp="30" forcerange="-10 10"/>
      </default>
      <default class="gripper_finger">
        <joint type="slide" range="0 0.035" damping="8" armature="0.01" solreflimit="0.008 1" solimplimit="0.95 0.99 0.001"/>
        <position kp="600" ctrlrange="-0.045 0.035" forcerange="-25 25"/>
      </default>
    </default>
  </default>
  <worldbody>
    <!-- Parked 0.5 m above the table top (z = 0.75), clear of every scene's geometry. -->
    <body name="gripper" pos="0 0 1.25" gravcomp="1" childclass="gripper">
      <joint name="gripper_x" class="gripper_slide" axis="1 0 0"/>
      <joint name="gripper_y" class="gripper_slide" axis="0 1 0"/>
      <!-- ref = the parked height, so that each slide coordinate is the TCP's world coordinate. -->
      <joint name="gripper_z" class="gripper_slide" axis="0 0 1" ref="1.25"/>
      <joint name="gripper_yaw" class="gripper_hinge" axis="0 0 1"/>
      <joint name="gripper_pitch" class="gripper_hinge" axis="0 1 0"/>
      <joint name="gripper_roll" class="gripper_hinge" axis="1 0 0"/>
      <inertial pos="0 0 0.085" mass="0.35" diaginertia="4e-4 2e-4 4e-4"/>
      <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0.2 0.2 1" group="3"/>
      <!-- The palm (contype 4) touches the object and, being wider than the pads, the scenery
           too (conaffinity 1): lowered beside a wall or tilted toward the table it would
           otherwise pass through them where the pads do not. -->
      <geom name="palm" pos="0 0 0.085" size="0.03 0.05 0.02" conaffinity="1"/>
      <body name="finger_left" gravcomp="1">
        <joint name="finger_left" class="gripper_finger" axis="0 1 0"/>
        <inertial pos="0 0.006 0.0275" mass="0.04" diaginertia="2e-5 2e-5 3e-6"/>
        <geom name="finger_left" pos="0 0.006 0.0275" size="0.01 0.006 0.0375" rgba="0.25 0.5 0.8 1"/>
      </body>
      <body name="finger_right" gravcomp="1">
        <joint name="finger_right" class="gripper_finger" axis="0 -1 0"/>
        <inertial pos="0 -0.006 0.0275" mass="0.04" diaginertia="2e-5 2e-5 3e-6"/>
        <geom name="finger_right" pos="0 -0.006 0.0275" size="0.01 0.006 0.0375" rgba="0.25 0.5 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <!-- "home": parked, fingers open, actuator targets equal to the pose so nothing moves. Scene
       assembly (mjx_preafford.sim.scene) rebuilds this key when it adds an object. -->
  <keyframe>
    <key name="home" qpos="0 0 1.25 0 0 0 0.035 0.035" ctrl="0 0 1.25 0 0 0 0.035 0.035"/>
  </keyframe>
  <actuator>
    <position name="gripper_x" joint="gripper_x" class="gripper_slide"/>
    <position name="gripper_y" joint="gripper_y" class="gripper_slide"/>
    <position name="gripper_z" joint="gripper_z" class="gripper_slide"/>
    <position name="gripper_yaw" joint="gripper_yaw" class="gripper_hinge"/>
    <position name="gripper_pitch" joint="gripper_pitch" class="gripper_hinge"/>
    <position name="gripper_roll" joint="gripper_roll" class="gripper_hinge"/>
    <position name="finger_left" joint="finger_left" class="gripper_finger"/>
    <position name="finger_right" joint="finger_right" class="gripper_finger"/>
  </actuator>
</mujoco>
