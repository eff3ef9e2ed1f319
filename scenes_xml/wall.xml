<!--
  Wall scene: a table with a wall standing on it at x = -0.30.
  Real scale, metres. The table top is at z = 0.75 m, 0.90 x 0.90 m (x, y in [-0.45, 0.45]); the
  floor (z = 0) lies 0.75 m below it so a fallen object is detectable. Objects start near the
  table centre. The training scenes (edge, wall, slope, slot) put their features in the
  directions multi.xml has them (edge +x, wall -x, slope +y, slot -y); the multi scene, held out
  of training, places and sizes each differently (multi.xml), so evaluation on it tests new
  feature geometry.
  Mechanism: a flat object pushed toward -x jams against the wall; pushed further at its
  trailing end it tilts up the wall (leaning), which exposes its lower face near the wall to a
  pinch across its thickness. The wall is 0.20 m tall: a 0.46 m keyboard leaning at 25 degrees
  reaches 0.19 m.
  Open it: python -m mujoco.viewer --mjcf=scenes_xml/wall.xml
-->
<mujoco model="wall">
  <include file="common.xml"/>
  <include file="gripper.xml"/>
  <worldbody>
    <!-- The table: one box from the floor to the top surface. -->
    <geom name="table" class="env" pos="0 0 0.375" size="0.45 0.45 0.375" material="table_mat"/>
    <!-- Wall: a vertical face at x = -0.30 on the table, 0.20 m tall, 0.31 m wide (y in [-0.17, 0.14],
         clear of where the slot and the slope scenes have their features), 30 mm thick. -->
    <geom name="wall" class="env" pos="-0.315 -0.015 0.85" size="0.015 0.155 0.10"/>
  </worldbody>
</mujoco>
