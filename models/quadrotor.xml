<!--
  Quadrotor of the ACNFC paper (acnfc-fuzzy-critic-quadrotor, Section 2.1, Table 1, Eq. 7).

  This file is the single source of the vehicle's mass and geometry; models/params.py holds the same
  Table 1 values as a dataclass and tests/test_model_xml.py asserts that the two agree.

  Rotor placement, worked out from Eq. 7 (l = 2*sqrt(2) cm = 0.0282842712474619 m):
    A thrust T_i along body z at site (x_i, y_i, 0) gives the torque r x F = (y_i T_i, -x_i T_i, 0).
    Eq. 7 row U2 = tau_x = b l (-W1 - W2 + W3 + W4)  (W_i = Omega_i^2)  =>  y_1 = y_2 = -l, y_3 = y_4 = +l
    Eq. 7 row U3 = tau_y = b l ( W1 - W2 + W3 - W4)                     =>  x_1 = x_3 = -l, x_2 = x_4 = +l
    so the rotors sit at (+-l, +-l): an X frame whose arms are sqrt(2) l = 4 cm long, and Table 1's l is
    the moment arm about the x and y axes, not the arm length.
  Spin directions, from Eq. 7 row U4 = d(-W1 + W2 + W3 - W4) and tau_zi = -sign(Omega_i) d W_i:
    rotors 1 and 4 (one diagonal) spin about +z and push the body about -z: gear torque -d/b;
    rotors 2 and 3 (the other diagonal) spin about -z: gear torque +d/b.
  With ctrl = T_i = b Omega_i^2 (newtons) and gear "0 0 1 0 0 k", MuJoCo applies T_i along the site's z axis
  and k T_i about it, which is exactly Eq. 7's thrust and drag torque: d/b = 8.8e-10 / 2.9e-8.

  Timestep: 0.01 s, the paper's fixed Simulink step, so one MuJoCo step is one control period and the
  rotor speeds are held (zero-order hold) over it, as in the paper. RK4 at this step agrees with a DOP853
  reference to well under a millimetre over a 2 s aggressive open-loop flight (tests/test_plant_dynamics.py
  states the measured error); the fastest closed-loop mode the controllers excite is far below the
  RK4 stability limit (|lambda| dt < 2.8).
-->
<mujoco model="acnfc_quadrotor">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="RK4">
    <!-- Free flight: there is nothing to collide with, and contacts would only cost time. -->
    <flag contact="disable"/>
  </option>

  <!-- Visual only, for rendered frames and videos (sims/render.py): a skybox, a floor grid, a light and a
       tracking camera. None of it has mass or collides (contype/conaffinity 0, inertiafromgeom="false") and the
       compiled dynamics are bit-identical without it (tests/test_render.py builds both and steps them). -->
  <visual>
    <!-- Offscreen buffer large enough for 1280 x 720 frames (the default is 640 x 480). -->
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <quality shadowsize="2048"/>
    <!-- Clip distances are multiples of the model's extent (0.12 m, the airframe): zfar 500 x = 60 m keeps
         the floor in view out to the horizon (the default 50 x cut it off 6 m away); znear 0.05 x = 6 mm. -->
    <map znear="0.05" zfar="500"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="512" height="3072"/>
    <!-- One checker square per half metre (texuniform: texrepeat counts per metre), so that motion over
         the metres the trajectories cover shows against the floor while the camera follows the vehicle. -->
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.4" rgb2="0.22 0.26 0.3" width="512" height="512" mark="edge" markrgb="0.75 0.75 0.75"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
  </asset>

  <default>
    <!-- Visual geoms: no mass (inertiafromgeom="false") and no collisions, so the inertia is Table 1's. -->
    <geom contype="0" conaffinity="0" group="1"/>
    <site type="cylinder" size="0.006 0.002" rgba="0.9 0.5 0.1 1"/>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <!-- The floor sits 5 cm below the start (z = 0) so that a vehicle starting at rest is seen above it. -->
    <geom name="floor" type="plane" pos="0 0 -0.05" size="0 0 0.05" material="grid"/>
    <!-- "track" keeps a fixed offset from the vehicle's centre of mass (the world's subtree, which holds only
         the vehicle) and a fixed orientation: the 10 cm airframe fills a third of the frame and the floor
         grid shows the motion. Metres of path and the 10 m spiral are the Rerun 3-D view's job. -->
    <camera name="track" mode="trackcom" pos="0 -0.338 0.123" xyaxes="1 0 0 0 0.342 0.940" fovy="45"/>
    <body name="quadrotor" pos="0 0 0">
      <freejoint name="root"/>
      <!-- Table 1: m = 40 g, Ix = Iy = 2.093e-5, Iz = 4.122e-5 kg m^2; centre of mass at the body origin. -->
      <inertial pos="0 0 0" mass="0.040" diaginertia="2.093e-5 2.093e-5 4.122e-5"/>
      <geom name="hub" type="box" size="0.012 0.012 0.004" rgba="0.2 0.2 0.2 1"/>
      <geom name="arm_1_4" type="capsule" fromto="-0.0282842712474619 -0.0282842712474619 0 0.0282842712474619 0.0282842712474619 0" size="0.002" rgba="0.3 0.3 0.3 1"/>
      <geom name="arm_2_3" type="capsule" fromto="0.0282842712474619 -0.0282842712474619 0 -0.0282842712474619 0.0282842712474619 0" size="0.002" rgba="0.3 0.3 0.3 1"/>
      <geom name="disc_1" type="cylinder" pos="-0.0282842712474619 -0.0282842712474619 0.004" size="0.02 0.0005" rgba="0.2 0.6 1 0.4"/>
      <geom name="disc_2" type="cylinder" pos="0.0282842712474619 -0.0282842712474619 0.004" size="0.02 0.0005" rgba="1 0.3 0.3 0.4"/>
      <geom name="disc_3" type="cylinder" pos="-0.0282842712474619 0.0282842712474619 0.004" size="0.02 0.0005" rgba="1 0.3 0.3 0.4"/>
      <geom name="disc_4" type="cylinder" pos="0.0282842712474619 0.0282842712474619 0.004" size="0.02 0.0005" rgba="0.2 0.6 1 0.4"/>
      <!-- Rotor sites at (+-l, +-l, 0), in the plane of the centre of mass, axes aligned with the body. -->
      <site name="rotor1" pos="-0.0282842712474619 -0.0282842712474619 0"/>
      <site name="rotor2" pos="0.0282842712474619 -0.0282842712474619 0"/>
      <site name="rotor3" pos="-0.0282842712474619 0.0282842712474619 0"/>
      <site name="rotor4" pos="0.0282842712474619 0.0282842712474619 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- ctrl = rotor thrust T_i = b Omega_i^2 in newtons; ctrlrange [0, b Omega_max^2] with
         Omega_max = 31000 rpm = 3246.312408709453 rad/s, b = 2.9e-8 N s^2/rad^2. -->
    <motor name="rotor1" site="rotor1" gear="0 0 1 0 0 -0.030344827586206893" ctrllimited="true" ctrlrange="0 0.30561778339328816"/>
    <motor name="rotor2" site="rotor2" gear="0 0 1 0 0 0.030344827586206893" ctrllimited="true" ctrlrange="0 0.30561778339328816"/>
    <motor name="rotor3" site="rotor3" gear="0 0 1 0 0 0.030344827586206893" ctrllimited="true" ctrlrange="0 0.30561778339328816"/>
    <motor name="rotor4" site="rotor4" gear="0 0 1 0 0 -0.030344827586206893" ctrllimited="true" ctrlrange="0 0.30561778339328816"/>
  </actuator>
</mujoco>
