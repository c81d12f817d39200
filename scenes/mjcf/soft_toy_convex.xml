<mujoco model="mjx_push_soft_toy">
  <!-- mjx_push scene: object soft_toy, convex surface (python -m mjx_push.scenes.export) -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" solver="Newton" iterations="10" ls_iterations="10" cone="elliptic" impratio="1.0" integrator="Euler"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <custom><numeric name="max_contact_points" data="12"/></custom>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="visual"><geom group="1" mass="0" density="0"/></default>
  </default>
  <asset>
    <hfield name="surface" nrow="3" ncol="65" size="0.4 0.4 0.045 0.02" elevation="0 0 0 0 0 0.0712469 0.139742 0.205505 0.268553 0.328904 0.386573 0.441576 0.493928 0.543642 0.590731 0.635208 0.677084 0.716369 0.753074 0.787208 0.818779 0.847796 0.874266 0.898195 0.91959 0.938455 0.954795 0.968615 0.979917 0.988705 0.994981 0.998745 1 0.998745 0.994981 0.988705 0.979917 0.968615 0.954795 0.938455 0.91959 0.898195 0.874266 0.847796 0.818779 0.787208 0.753074 0.716369 0.677084 0.635208 0.590731 0.543642 0.493928 0.441576 0.386573 0.328904 0.268553 0.205505 0.139742 0.0712469 0 0 0 0 0 0 0 0 0 0 0.0712469 0.139742 0.205505 0.268553 0.328904 0.386573 0.441576 0.493928 0.543642 0.590731 0.635208 0.677084 0.716369 0.753074 0.787208 0.818779 0.847796 0.874266 0.898195 0.91959 0.938455 0.954795 0.968615 0.979917 0.988705 0.994981 0.998745 1 0.998745 0.994981 0.988705 0.979917 0.968615 0.954795 0.938455 0.91959 0.898195 0.874266 0.847796 0.818779 0.787208 0.753074 0.716369 0.677084 0.635208 0.590731 0.543642 0.493928 0.441576 0.386573 0.328904 0.268553 0.205505 0.139742 0.0712469 0 0 0 0 0 0 0 0 0 0 0.0712469 0.139742 0.205505 0.268553 0.328904 0.386573 0.441576 0.493928 0.543642 0.590731 0.635208 0.677084 0.716369 0.753074 0.787208 0.818779 0.847796 0.874266 0.898195 0.91959 0.938455 0.954795 0.968615 0.979917 0.988705 0.994981 0.998745 1 0.998745 0.994981 0.988705 0.979917 0.968615 0.954795 0.938455 0.91959 0.898195 0.874266 0.847796 0.818779 0.787208 0.753074 0.716369 0.677084 0.635208 0.590731 0.543642 0.493928 0.441576 0.386573 0.328904 0.268553 0.205505 0.139742 0.0712469 0 0 0 0 0"/>
    <mesh name="soft_toy_part0" vertex="0.045 8.341045e-19 0 0.03897114 0.0175 0 0.0225 0.03031089 0 2.755455e-18 0.035 0 -0.0225 0.03031089 0 -0.03897114 0.0175 0 -0.045 5.120368e-18 0 -0.03897114 -0.0175 0 -0.0225 -0.03031089 0 -8.266366e-18 -0.035 0 0.0225 -0.03031089 0 0.03897114 -0.0175 0 0.045 8.341045e-19 0.06 0.03897114 0.0175 0.06 0.0225 0.03031089 0.06 2.755455e-18 0.035 0.06 -0.0225 0.03031089 0.06 -0.03897114 0.0175 0.06 -0.045 5.120368e-18 0.06 -0.03897114 -0.0175 0.06 -0.0225 -0.03031089 0.06 -8.266366e-18 -0.035 0.06 0.0225 -0.03031089 0.06 0.03897114 -0.0175 0.06"/>
    <material name="foam" rgba="0.78 0.8 0.82 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0.1 -0.43 1.2" dir="0 0 -1" directional="true"/>
    <camera name="overview" pos="0.115 -0.43 1.1" xyaxes="0 -1 0 1 0 0"/>
    <geom name="surface" type="hfield" hfield="surface" pos="0.115 -0.43 0.04500001" material="foam"/>
    <body name="object" pos="-0.02 -0.33 0.0833982" quat="0.9988064 0 -0.04884369 0">
      <freejoint name="object"/>
      <inertial pos="6.850029e-19 -2.790251e-19 0.04830068" mass="0.06" fullinertia="7.267263e-05 8.032217e-05 4.006023e-05 -1.150805e-21 7.521612e-22 -1.222262e-21"/>
      <geom name="soft_toy_part0" type="mesh" mesh="soft_toy_part0" rgba="0.85 0.55 0.3 1"/>
      <geom name="soft_toy_part1" type="cylinder" size="0.03 0.025" pos="0 8.341045e-19 0.085" rgba="0.85 0.55 0.3 1"/>
      <geom name="foot0" type="sphere" group="3" size="0.005" pos="0.009777404 2.928044e-05 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot1" type="sphere" group="3" size="0.005" pos="-0.03239937 -0.006645917 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot2" type="sphere" group="3" size="0.005" pos="0.03259896 -0.005539189 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot3" type="sphere" group="3" size="0.005" pos="-0.02524397 0.01646991 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot4" type="sphere" group="3" size="0.005" pos="-0.01192065 -0.02221322 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot5" type="sphere" group="3" size="0.005" pos="0.01327688 -0.02198499 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot6" type="sphere" group="3" size="0.005" pos="0.02447538 0.01690214 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot7" type="sphere" group="3" size="0.005" pos="-0.0003993089 0.02340532 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot8" type="sphere" group="3" size="0.005" pos="-0.01065016 0.0002198828 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="notch" class="visual" type="box" pos="0.039 0 0.06" size="0.006 0.0015 0.0005" rgba="0.05 0.05 0.05 1"/>
    </body>
    <body name="sensor" mocap="true" pos="-0.085 -0.33 0.1004688" quat="0 -0.7071068 -0 -0.7071068">
      <geom name="tip" type="sphere" size="0.02" rgba="0.1 0.1 0.1 1"/>
      <geom name="skin_base" class="visual" type="cylinder" fromto="0 0 0 0 0 -0.02" size="0.02" rgba="0.1 0.1 0.1 1"/>
      <geom name="housing" class="visual" type="cylinder" fromto="0 0 -0.02 0 0 -0.08" size="0.022" rgba="0.9 0.9 0.9 1"/>
      <geom name="mount" class="visual" type="box" pos="0.06 0 -0.09" size="0.06 0.022 0.008" rgba="0.3 0.3 0.35 1"/>
      <geom name="flange" class="visual" type="cylinder" fromto="0.12 0 -0.09 0.14 0 -0.09" size="0.032" rgba="0.6 0.6 0.65 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="tip_soft_toy_part0" geom1="tip" geom2="soft_toy_part0" condim="4" margin="0" gap="0" friction="0.36 0.36 0.005 0.0001 0.0001" solref="0.045 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="tip_soft_toy_part1" geom1="tip" geom2="soft_toy_part1" condim="4" margin="0" gap="0" friction="0.36 0.36 0.005 0.0001 0.0001" solref="0.045 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot0_surface" geom1="surface" geom2="foot0" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot1_surface" geom1="surface" geom2="foot1" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot2_surface" geom1="surface" geom2="foot2" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot3_surface" geom1="surface" geom2="foot3" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot4_surface" geom1="surface" geom2="foot4" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot5_surface" geom1="surface" geom2="foot5" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot6_surface" geom1="surface" geom2="foot6" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot7_surface" geom1="surface" geom2="foot7" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot8_surface" geom1="surface" geom2="foot8" condim="3" margin="0" gap="0" friction="0.6 0.6 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
  </contact>
</mujoco>
