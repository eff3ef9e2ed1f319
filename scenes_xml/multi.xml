<!--
  Multi scene: one table with all four features: edge on +x, wall on -x, slope on +y, slot on -y.
  Real scale, metres. The table top is at z = 0.75 m, 0.90 x 0.90 m (x, y in [-0.45, 0.45]); the
  floor (z = 0) lies 0.75 m below it so a fallen object is detectable. Objects start near the
  table centre. Every scene puts its feature where multi.xml has it (edge +x, wall -x, slope +y,
  slot -y), so a policy trained on one scene meets the same geometry in the multi scene.
  The same geometry as the four single-feature scenes, so the features do not overlap: the
  wall ends at y = -0.17 before the slot begins (-0.18) and at 0.14 before the slope (0.15).
  Open it: python -m mujoco.viewer --mjcf=scenes_xml/multi.xml
-->
<mujoco model="multi">
  <include file="common.xml"/>
  <include file="gripper.xml"/>
  <worldbody>
    <!-- The table, split by the slot: the main part (y in [-0.18, 0.45]), the strip beyond the slot
         (y in [-0.45, -0.30]) and the slot's bottom (top surface 0.08 m below the table top). -->
    <geom name="table" class="env" pos="0 0.135 0.375" size="0.45 0.315 0.375" material="table_mat"/>
    <geom name="table_far" class="env" pos="0 -0.375 0.375" size="0.45 0.075 0.375" material="table_mat"/>
    <geom name="slot_bottom" class="env" pos="0 -0.24 0.335" size="0.45 0.06 0.335" material="table_mat"/>
    <!-- Wall: a vertical face at x = -0.30 on the table, 0.20 m tall, 0.31 m wide (y in [-0.17, 0.14],
         clear of the slot and the slope of multi.xml), 30 mm thick. -->
    <geom name="wall" class="env" pos="-0.315 -0.015 0.85" size="0.015 0.155 0.10"/>
    <!-- Slope: a ramp rising at 20 degrees toward +y, from the table surface at y = 0.15 to a ridge
         0.07 m high at y = 0.342 (incline 0.205 m long), x in [-0.25, 0.30]. A box rotated 20 degrees
         about x whose top face is the incline, 80 mm thick so that its back face (leaning 20 degrees)
         reaches into the table: no gap under the back of the ramp for a pad or a thin object. -->
    <geom name="slope" class="env" pos="0.025 0.25984 0.74741" euler="0.349066 0 0"
          size="0.275 0.102333 0.04"/>
  </worldbody>
</mujoco>
