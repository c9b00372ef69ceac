<!-- A quadrotor in the plus configuration, as plant/physics.py puts one into its world for each
     robot of a 3D single-integrator scenario: every $$-field is filled from the scenario's
     [plant.quadrotor] (the robot's index $i, its start position $x $y $z). Rotor k sits at
     arm (cos k pi/2, sin k pi/2, 0) and pushes along the body's z axis; its drag torque about z
     is torque_coefficient times its thrust, the sign alternating (rotors 0 and 2 turn one way,
     1 and 3 the other). Each rotor follows its thrust command with a first-order lag
     (motor_time_constant). The body and the rotor discs collide with other robots. -->
<mujoco model="quadrotor">
  <worldbody>
    <body name="robot$i" pos="$x $y $z">
      <freejoint name="robot$i"/>
      <inertial pos="0 0 0" mass="$mass" diaginertia="$ixx $iyy $izz"/>
      <geom name="body$i" type="box" size="0.05 0.05 0.02" mass="0" contype="2" conaffinity="2" rgba="0.3 0.3 0.3 1"/>
      <geom type="cylinder" size="$rotor_radius 0.005" pos="$arm 0 0.025" mass="0" contype="2" conaffinity="2" rgba="0.8 0.2 0.2 0.6"/>
      <geom type="cylinder" size="$rotor_radius 0.005" pos="0 $arm 0.025" mass="0" contype="2" conaffinity="2" rgba="0.2 0.8 0.2 0.6"/>
      <geom type="cylinder" size="$rotor_radius 0.005" pos="-$arm 0 0.025" mass="0" contype="2" conaffinity="2" rgba="0.2 0.8 0.2 0.6"/>
      <geom type="cylinder" size="$rotor_radius 0.005" pos="0 -$arm 0.025" mass="0" contype="2" conaffinity="2" rgba="0.2 0.8 0.2 0.6"/>
      <site name="rotor0_$i" pos="$arm 0 0"/>
      <site name="rotor1_$i" pos="0 $arm 0"/>
      <site name="rotor2_$i" pos="-$arm 0 0"/>
      <site name="rotor3_$i" pos="0 -$arm 0"/>
    </body>
  </worldbody>
  <actuator>
    <general name="rotor0_$i" site="rotor0_$i" gear="0 0 1 0 0 $torque_coefficient" ctrlrange="0 $thrust_max"
             ctrllimited="true" dyntype="filter" dynprm="$motor_time_constant"/>
    <general name="rotor1_$i" site="rotor1_$i" gear="0 0 1 0 0 -$torque_coefficient" ctrlrange="0 $thrust_max"
             ctrllimited="true" dyntype="filter" dynprm="$motor_time_constant"/>
    <general name="rotor2_$i" site="rotor2_$i" gear="0 0 1 0 0 $torque_coefficient" ctrlrange="0 $thrust_max"
             ctrllimited="true" dyntype="filter" dynprm="$motor_time_constant"/>
    <general name="rotor3_$i" site="rotor3_$i" gear="0 0 1 0 0 -$torque_coefficient" ctrlrange="0 $thrust_max"
             ctrllimited="true" dyntype="filter" dynprm="$motor_time_constant"/>
  </actuator>
</mujoco>
