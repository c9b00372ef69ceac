<!-- A differential-drive ground robot, as plant/physics.py puts one into its world for each robot
     of a unicycle scenario: every $$-field is filled from the scenario's [plant.ground] (the robot's
     index $i, its start pose $x $y and heading quaternion $qw $qz). The body frame sits on the
     wheel axle, x forward. The wheels are thin ellipsoids (a tyre 8 mm wide: one contact point with
     the floor, as cheap as a sphere's), the casters frictionless balls. Only the bodies collide with other
     robots (contype 2); wheels and casters touch only the floor (contype 1). -->
<mujoco model="ground-robot">
  <worldbody>
    <body name="robot$i" pos="$x $y $wheel_radius" quat="$qw 0 0 $qz">
      <freejoint name="robot$i"/>
      <geom name="body$i" type="cylinder" size="$radius $half_height" pos="0 0 $body_z" mass="$mass"
            contype="2" conaffinity="2" rgba="0.2 0.5 0.8 1"/>
      <geom name="caster_front$i" type="sphere" size="$caster_radius" pos="$caster_x 0 $caster_z" mass="0.001"
            contype="1" conaffinity="0" condim="1"/>
      <geom name="caster_back$i" type="sphere" size="$caster_radius" pos="-$caster_x 0 $caster_z" mass="0.001"
            contype="1" conaffinity="0" condim="1"/>
      <body name="wheel_left$i" pos="0 $half_track 0">
        <joint name="wheel_left$i" type="hinge" axis="0 1 0" armature="$armature"/>
        <geom type="ellipsoid" size="$wheel_radius 0.004 $wheel_radius" mass="$wheel_mass" contype="1" conaffinity="0" condim="3"
              friction="$friction 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="wheel_right$i" pos="0 -$half_track 0">
        <joint name="wheel_right$i" type="hinge" axis="0 1 0" armature="$armature"/>
        <geom type="ellipsoid" size="$wheel_radius 0.004 $wheel_radius" mass="$wheel_mass" contype="1" conaffinity="0" condim="3"
              friction="$friction 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="wheel_left$i" joint="wheel_left$i" ctrlrange="-$torque_max $torque_max" ctrllimited="true"/>
    <motor name="wheel_right$i" joint="wheel_right$i" ctrlrange="-$torque_max $torque_max" ctrllimited="true"/>
  </actuator>
</mujoco>
