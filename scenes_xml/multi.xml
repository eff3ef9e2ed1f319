<!--
  Multi scene (held out of training): one table with all four features, each at a place and of a
  size that no training scene uses, so that evaluation on it tests generalisation to new feature
  geometry. Real scale, metres. The table top is at z = 0.75 m; the floor (z = 0) lies 0.75 m
  below it so a fallen object is detectable. Objects start near the table centre.

  | feature | training scenes (edge, wall, slope, slot) | here |
  | edge | table border at x = +0.45 | x = +0.40 (the table is 0.85 m along x) |
  | wall | face x = -0.30, 0.20 m tall, 0.31 m wide, 30 mm thick | face x = -0.24, 0.14 m tall, 0.40 m wide, 25 mm thick |
  | slope | 20 deg, from y = 0.15 to a ridge 0.07 m high (y = 0.342), x in [-0.25, 0.30] | 22 deg, from y = 0.22 to a ridge 0.055 m high (y = 0.356), x in [-0.20, 0.25] |
  | slot | y in [-0.30, -0.18]: 0.12 m wide, 0.08 m deep | y in [-0.32, -0.22]: 0.10 m wide, 0.07 m deep |

  Still shared with the training scenes: the direction each feature lies in from the table centre
  (edge +x, wall -x, slope rising toward +y, slot -y, all axis-aligned), the table's height and
  material, and the features' kinds. The features do not overlap: the wall (y in [-0.20, 0.20])
  ends 2 cm before the slot's near rim (-0.22) and the slope's foot (0.22).
  Open it: python -m mujoco.viewer --mjcf=scenes_xml/multi.xml
-->
<mujoco model="multi">
  <include file="common.xml"/>
  <include file="gripper.xml"/>
  <worldbody>
    <!-- The table (x in [-0.45, 0.40]), split by the slot: the main part (y in [-0.22, 0.45]), the
         strip beyond the slot (y in [-0.45, -0.32]) and the slot's bottom (top surface 0.07 m below
         the table top). -->
    <geom name="table" class="env" pos="-0.025 0.115 0.375" size="0.425 0.335 0.375" material="table_mat"/>
    <geom name="table_far" class="env" pos="-0.025 -0.385 0.375" size="0.425 0.065 0.375" material="table_mat"/>
    <geom name="slot_bottom" class="env" pos="-0.025 -0.27 0.34" size="0.425 0.05 0.34" material="table_mat"/>
    <!-- Wall: a vertical face at x = -0.24 on the table, 0.14 m tall, 0.40 m wide (y in [-0.20, 0.20]),
         25 mm thick. -->
    <geom name="wall" class="env" pos="-0.2525 0 0.82" size="0.0125 0.20 0.07"/>
    <!-- Slope: a ramp rising at 22 degrees toward +y, from the table surface at y = 0.22 to a ridge
         0.055 m high at y = 0.356 (incline 0.147 m long), x in [-0.20, 0.25]. A box rotated 22 degrees
         about x whose top face is the incline, 80 mm thick so that its back face reaches into the
         table (its lower back corner 0.019 m below the table top, the face meeting the table at
         y = 0.378): no gap under the back of the ramp. tan 22 deg = 0.40, below the object-ramp
         friction of 0.5: an object on it does not slide back. -->
    <geom name="slope" class="env" pos="0.025 0.30305 0.74041" euler="0.383972 0 0"
          size="0.225 0.073410 0.04"/>
  </worldbody>
</mujoco>
