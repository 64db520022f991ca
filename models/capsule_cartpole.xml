<!--
  A cart-pole unlike nnsmc's twin, for `nnsmc run --plant mujoco --model models/capsule_cartpole.xml`
  and tests/test_any_mjcf.py.

  * cart: a 5 kg box on the slide joint "rail" (names differ from the twin's on purpose);
  * pole: a capsule of 0.8 kg (radius 0.02 m, segment 0.6 m from the hinge up), so the mass is
    distributed: centre of mass 0.3 m above the hinge, inertia of a cylinder plus two hemispheres;
  * hinge "pivot" 0.05 m above the cart's origin with its axis REVERSED (0 -1 0): MuJoCo's qpos is
    -theta in nnsmc's convention (bob at y + l sin theta), which identification must find;
  * motor "drive" with gear 5 and ctrlrange [-10, 10]: a force limit of 50 N;
  * a little joint damping (reported by identification, not used by the nominal model);
  * inertia from the geoms (no <inertial>), contacts off, RK4 (nnsmc replaces dt and integrator).
-->
<mujoco model="capsule_cartpole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light name="top" pos="0 0 3"/>
    <geom name="floor" type="plane" pos="0 0 -0.2" size="5 1 0.1" rgba="0.3 0.3 0.35 1"/>
    <body name="trolley" pos="0 0 0">
      <joint name="rail" type="slide" axis="1 0 0" damping="0.02"/>
      <geom name="trolley" type="box" size="0.15 0.1 0.05" mass="5" rgba="0.2 0.45 0.8 1"/>
      <body name="stick" pos="0 0 0.05">
        <joint name="pivot" type="hinge" axis="0 -1 0" damping="0.001"/>
        <geom name="stick" type="capsule" fromto="0 0 0 0 0 0.6" size="0.02" mass="0.8" rgba="0.85 0.85 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="drive" joint="rail" gear="5" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
