<!--
  Slope scene: a table with a ramp on it rising toward +y.
  Real scale, metres. The table top is at z = 0.75 m, 0.90 x 0.90 m (x, y in [-0.45, 0.45]); the
  floor (z = 0) lies 0.75 m below it so a fallen object is detectable. Objects start near the
  table centre. The training scenes (edge, wall, slope, slot) put their features in the
  directions multi.xml has them (edge +x, wall -x, slope +y, slot -y); the multi scene, held out
  of training, places and sizes each differently (multi.xml), so evaluation on it tests new
  feature geometry.
  Mechanism: a flat object pushed toward +y rides up the 20-degree ramp; once its leading end
  passes the ridge it overhangs 0.07 m above the table, high enough for the lower finger (12 mm
  thick) to pass beneath it. 20 degrees (tan = 0.36) is below the object-ramp friction of 0.5,
  so an object on the ramp does not slide back; the ridge leaves 0.108 m of table behind it
  (0.082 m beyond the foot of the ramp's back face).
  Open it: python -m mujoco.viewer --mjcf=scenes_xml/slope.xml
-->
<mujoco model="slope">
  <include file="common.xml"/>
  <include file="gripper.xml"/>
  <worldbody>
    <!-- The table: one box from the floor to the top surface. -->
    <geom name="table" class="env" pos="0 0 0.375" size="0.45 0.45 0.375" material="table_mat"/>
    <!-- Slope: a ramp rising at 20 degrees toward +y, from the table surface at y = 0.15 to a ridge
         0.07 m high at y = 0.342 (incline 0.205 m long), x in [-0.25, 0.30]. A box rotated 20 degrees
         about x whose top face is the incline, 80 mm thick so that its back face (leaning 20 degrees)
         reaches into the table: no gap under the back of the ramp for a pad or a thin object. -->
    <geom name="slope" class="env" pos="0.025 0.25984 0.74741" euler="0.349066 0 0"
          size="0.275 0.102333 0.04"/>
  </worldbody>
</mujoco>
