<!--
  TurtleBot3 Waffle for the HDDPG maze simulator: a planar kinematic base.

  Dimensions from the ROBOTIS description: footprint 0.281 m x 0.306 m, wheel radius 0.033 m,
  wheel separation 0.287 m, about 1.8 kg. The body frame `base_footprint` sits on the floor under
  the wheel axle; the chassis and the LDS-01 lidar sit 0.064 m behind it.

  The base moves on two slides and a yaw hinge. Three velocity servos act in the body frame
  (site transmission at base_footprint): forward speed, lateral speed (held at zero: the wheels
  do not slip sideways) and yaw rate. The simulator turns a commanded (v, w) into the two wheel
  speeds of a differential drive and back, so the servos see exactly what the wheels would give;
  the wheels themselves are visual. This is SPEC section 2's "kinematic base" option: commands are
  tracked exactly, contacts with walls still push back, and it steps about 3x faster than a
  wheeled model with floor contacts (docs/simulator.md has the comparison).

  Geom groups: 0 = walls (the only group the lidar sees), 2 = visual, 3 = collision.
  Contact bits: only the chassis touches walls (bit 2).
-->
<mujoco model="turtlebot3_waffle">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 0"/>

  <default>
    <default class="waffle">
      <geom contype="0" conaffinity="0"/>
      <default class="visual">
        <geom group="2" density="0" rgba="0.25 0.25 0.28 1"/>
      </default>
      <default class="chassis">
        <geom group="3" conaffinity="2" rgba="0.4 0.4 0.45 0.3"/>
      </default>
      <default class="base_servo">
        <velocity kv="400"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base_footprint" childclass="waffle">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <site name="base_footprint" size="0.01"/>
      <geom name="chassis" class="chassis" type="box" size="0.1405 0.153 0.045" pos="-0.064 0 0.075" mass="1.8"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.1405 0.153 0.045" pos="-0.064 0 0.075"/>
      <geom name="wheel_left_visual" class="visual" type="cylinder" size="0.033 0.009" pos="0 0.1435 0.033"
            zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      <geom name="wheel_right_visual" class="visual" type="cylinder" size="0.033 0.009" pos="0 -0.1435 0.033"
            zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      <geom name="caster_left_visual" class="visual" type="sphere" size="0.015" pos="-0.177 0.064 0.015"/>
      <geom name="caster_right_visual" class="visual" type="sphere" size="0.015" pos="-0.177 -0.064 0.015"/>
      <geom name="lidar_visual" class="visual" type="cylinder" size="0.035 0.02" pos="-0.064 0 0.15"
            rgba="0.1 0.1 0.1 1"/>
      <site name="lidar" pos="-0.064 0 0.172" size="0.01"/>
    </body>
  </worldbody>

  <actuator>
    <velocity name="forward" class="base_servo" site="base_footprint" gear="1 0 0 0 0 0"/>
    <velocity name="lateral" class="base_servo" site="base_footprint" gear="0 1 0 0 0 0"/>
    <velocity name="yaw_rate" class="base_servo" joint="yaw" kv="40"/>
  </actuator>
</mujoco>
