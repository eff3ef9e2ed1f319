<!--
  Shared by every scene of mjx_preafford: physics options, materials, lights, the floor.
  Included (not loaded alone) by edge.xml, wall.xml, slope.xml, slot.xml and multi.xml.

  Units: metres, kilograms, seconds, radians.

  Solver settings follow what keeps MJX fast under vmap (shared/MJX-NOTES.md): few Newton
  iterations and line-search steps, since a batch runs until its slowest episode converges, and
  the Euler integrator with eulerdamp off (joint damping is then explicit; the gripper's gains
  in gripper.xml are chosen so that damping * dt / inertia stays below 0.8, inside the
  explicit stability limit of 2 at dt = 4 ms). 5 iterations and 4 line-search steps (10 and 8
  before): on 256 collector grasps MJX gave the same invalid flag as at 10 / 8 in every
  episode and the same label in every valid one, and ran 1.5x faster on the CPU
  (bench/bench_solver.py, BENCHMARKS.md).

  Timestep 4 ms: in MuJoCo C, the same collector episodes at 4 ms (with the phases of
  sim/config.py) and at 2 ms (with the longer phases used before) got the same grasp label in
  98.6 % and left pushed objects 1.5 mm apart (median), about the spread between MJX and C at one
  timestep (bench/bench_physics.py, BENCHMARKS.md); at 5 ms the fingers blew up in most grasps.

  Collision bits (contype / conaffinity), so that only pairs that matter get contact slots:
    1 = environment (table, wall, slope, slot)    contype 1, conaffinity 0
    2 = object                                    contype 2, conaffinity 1|4|8 = 13
    4 = gripper fingers                           contype 4, conaffinity 1
        gripper palm                              contype 4, conaffinity 1 (object and scenery)
    8 = floor                                     contype 8, conaffinity 0 (touches the object only)
  The environment never collides with itself, the gripper never with the floor.
-->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.004" iterations="5" ls_iterations="4" integrator="Euler" cone="pyramidal"
          solver="Newton" gravity="0 0 -9.81">
    <flag eulerdamp="disable"/>
  </option>
  <size memory="16M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <!-- A material is required: mjx.ray crashes on models without one (MJX-NOTES). -->
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.32 0.34 0.38" rgb2="0.26 0.28 0.31"/>
    <material name="floor_mat" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="table_mat" rgba="0.72 0.60 0.45 1"/>
    <material name="feature_mat" rgba="0.55 0.58 0.66 1"/>
    <material name="object_mat" rgba="0.85 0.35 0.25 1"/>
  </asset>
  <default>
    <default class="env">
      <!-- Static scenery: friction 0.5 (wood / laminate on plastic, ~0.3-0.6). -->
      <geom type="box" contype="1" conaffinity="0" friction="0.5 0.005 0.0001" condim="3"
            material="feature_mat"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0.6 -0.6 2.5" dir="-0.3 0.3 -1" diffuse="0.8 0.8 0.8" castshadow="true"/>
    <light name="fill" pos="-0.8 0.8 2.0" dir="0.4 -0.4 -1" diffuse="0.35 0.35 0.35" castshadow="false"/>
    <!-- The floor lies 0.75 m below the table top, so an object that fell off the table is
         unmistakable (its height drops by ~0.7 m). -->
    <geom name="floor" type="plane" size="3 3 0.05" material="floor_mat" contype="8" conaffinity="0"/>
    <camera name="overview" pos="1.4 -1.4 1.9" xyaxes="0.707 0.707 0 -0.38 0.38 0.84"/>
  </worldbody>
</mujoco>
