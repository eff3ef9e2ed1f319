<!--
  Edge scene: a bare table. The feature is the table border at x = +0.45.
  Real scale, metres. The table top is at z = 0.75 m, 0.90 x 0.90 m (x, y in [-0.45, 0.45]); the
  floor (z = 0) lies 0.75 m below it so a fallen object is detectable. Objects start near the
  table centre. The training scenes (edge, wall, slope, slot) put their features in the
  directions multi.xml has them (edge +x, wall -x, slope +y, slot -y); the multi scene, held out
  of training, places and sizes each differently (multi.xml), so evaluation on it tests new
  feature geometry.
  Mechanism: a flat object pushed toward +x until about a third of it overhangs the border
  (e.g. 50 mm of a 150 mm phone) can be pinched across its thickness from the overhang; the
  object stays on the table while its centre of mass is inside the border.
  Open it: python -m mujoco.viewer --mjcf=scenes_xml/edge.xml
-->
<mujoco model="edge">
  <include file="common.xml"/>
  <include file="gripper.xml"/>
  <worldbody>
    <!-- The table: one box from the floor to the top surface. -->
    <geom name="table" class="env" pos="0 0 0.375" size="0.45 0.45 0.375" material="table_mat"/>
  </worldbody>
</mujoco>
