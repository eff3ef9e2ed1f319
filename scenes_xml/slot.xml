<!--
  Slot scene: a table with a trench across it (y in [-0.30, -0.18], along x).
  Real scale, metres. The table top is at z = 0.75 m, 0.90 x 0.90 m (x, y in [-0.45, 0.45]); the
  floor (z = 0) lies 0.75 m below it so a fallen object is detectable. Objects start near the
  table centre. The training scenes (edge, wall, slope, slot) put their features in the
  directions multi.xml has them (edge +x, wall -x, slope +y, slot -y); the multi scene, held out
  of training, places and sizes each differently (multi.xml), so evaluation on it tests new
  feature geometry.
  Mechanism: an object pushed toward -y tips into the 0.12 m wide, 0.08 m deep trench once its
  centre of mass passes the near edge; its leading end drops toward the bottom and it rests
  tilted (about 30-45 degrees) on the near edge with its trailing part protruding above the
  table, where it can be pinched across its thickness. The width is chosen so that objects up
  to 0.24 m along the push (twice the width) tip in rather than bridge the trench; shorter ones
  than the width fall in flat (a failed push the critic must learn to avoid).
  Open it: python -m mujoco.viewer --mjcf=scenes_xml/slot.xml
-->
<mujoco model="slot">
  <include file="common.xml"/>
  <include file="gripper.xml"/>
  <worldbody>
    <!-- The table, split by the slot: the main part (y in [-0.18, 0.45]), the strip beyond the slot
         (y in [-0.45, -0.30]) and the slot's bottom (top surface 0.08 m below the table top). -->
    <geom name="table" class="env" pos="0 0.135 0.375" size="0.45 0.315 0.375" material="table_mat"/>
    <geom name="table_far" class="env" pos="0 -0.375 0.375" size="0.45 0.075 0.375" material="table_mat"/>
    <geom name="slot_bottom" class="env" pos="0 -0.24 0.335" size="0.45 0.06 0.335" material="table_mat"/>
  </worldbody>
</mujoco>
