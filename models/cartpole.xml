<!--
  Cart-pole of Singh & Padhy, Table 1: cart M = 1 kg, pole m = 0.1 kg,
  pole inertia about its centre of mass I = 0.006 kg m^2, hinge to centre of mass
  l = 0.3 m, g = 9.8 m/s^2, no friction.  theta is measured from upright; positive
  theta tips the pole towards +x (hinge about +y).  Contacts are off; the track
  length and force limit are scenario parameters applied with mujoco.MjSpec.
  Solver PGS: the only constraints are the joints' optional Coulomb friction
  (frictionloss) and the slider's range; for them PGS reaches the solution Newton
  reaches (10 s with friction: 1.3e-6 m apart, as far as Newton at its default
  tolerance is from Newton at 1e-12) in about 0.85 of Newton's time per step.
  Without friction there is no constraint and the solver never runs.
-->
<mujoco model="smcsim-cartpole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.8" solver="PGS">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint damping="0" frictionloss="0" armature="0"/>
  </default>

  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1"/>
    <geom name="rail" type="capsule" fromto="-3 0 0 3 0 0" size="0.01" rgba="0.4 0.4 0.45 1"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      <geom name="cart" type="box" size="0.1 0.06 0.04" rgba="0.2 0.45 0.8 1"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.3" mass="0.1" diaginertia="0.006 0.006 0.006"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 0.6" size="0.015" rgba="0.85 0.4 0.2 1"/>
        <site name="tip" pos="0 0 0.6" size="0.02"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="force" joint="slider" gear="1"/>
  </actuator>
</mujoco>
