<!--
  MuJoCo twin of the paper's cart-pendulum (eq. 1).

  * slide joint "slider" along +x carrying the cart (mass M), driven by the
    motor actuator "force" with gear 1, so ctrl is the force in newtons;
  * passive hinge "hinge" with axis 0 1 0, so qpos = +theta for the paper's
    convention (bob at (y + L sin theta, L cos theta));
  * the bob is a point mass m at distance L: an explicit <inertial> with a
    tiny inertia (MuJoCo rejects exactly zero); every visual geom is massless;
  * no damping, armature, friction or contact; RK4 at 1 ms.

  nnsmc edits M, m, L (and J, l, g, dt, the target marker) through MjSpec
  when it loads this file; the numbers below are the paper's nominal ones.
-->
<mujoco model="cartpole">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <visual>
    <quality shadowsize="1024"/>
    <global offwidth="1920" offheight="1080"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.20 0.22 0.25" rgb2="0.26 0.28 0.31" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="cart" rgba="0.20 0.45 0.80 1"/>
    <material name="pole" rgba="0.85 0.85 0.80 1"/>
    <material name="bob" rgba="0.90 0.35 0.20 1"/>
    <material name="rail" rgba="0.55 0.55 0.60 1"/>
    <material name="target" rgba="0.20 0.80 0.30 0.8"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -2 4" dir="0 0.4 -1" castshadow="true"/>
    <geom name="floor" type="plane" pos="0 0 -0.25" size="20 3 0.1" material="grid" contype="0" conaffinity="0"/>
    <geom name="rail" type="box" pos="0 0 -0.06" size="10 0.02 0.01" material="rail" contype="0" conaffinity="0" mass="0"/>
    <site name="target" type="cylinder" pos="2 0 -0.24" size="0.04 0.01" material="target"/>
    <site name="target_post" type="box" pos="2 0.06 0.0" size="0.005 0.005 0.24" material="target"/>
    <body name="cart" pos="0 0 0">
      <camera name="track" mode="trackcom" pos="0 -2.2 0.35" xyaxes="1 0 0 0 0.15 1"/>
      <joint name="slider" type="slide" axis="1 0 0" damping="0" armature="0" frictionloss="0"/>
      <inertial pos="0 0 0" mass="20" diaginertia="1 1 1"/>
      <geom name="cart" type="box" size="0.12 0.08 0.04" material="cart" contype="0" conaffinity="0" mass="0"/>
      <site name="force_origin" pos="0 0 0" size="0.01"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0" armature="0" frictionloss="0"/>
        <inertial pos="0 0 0.3" mass="1.8" diaginertia="1e-12 1e-12 1e-12"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0 0.3" size="0.008" material="pole" contype="0" conaffinity="0" mass="0"/>
        <geom name="bob" type="sphere" pos="0 0 0.3" size="0.03" material="bob" contype="0" conaffinity="0" mass="0"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="force" joint="slider" gear="1"/>
  </actuator>
</mujoco>
