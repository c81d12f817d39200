<mujoco model="mjx_push_circle">
  <!-- mjx_push scene: object circle, concave surface (python -m mjx_push.scenes.export) -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" solver="Newton" iterations="10" ls_iterations="10" cone="elliptic" impratio="1.0" integrator="Euler"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <custom><numeric name="max_contact_points" data="12"/></custom>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="visual"><geom group="1" mass="0" density="0"/></default>
  </default>
  <asset>
    <hfield name="surface" nrow="3" ncol="65" size="0.4 0.4 0.045 0.02" elevation="1 1 1 1 1 0.928753 0.860258 0.794495 0.731447 0.671096 0.613427 0.558424 0.506072 0.456358 0.409269 0.364792 0.322916 0.283631 0.246926 0.212792 0.181221 0.152204 0.125734 0.101805 0.0804103 0.0615452 0.0452049 0.0313852 0.0200828 0.011295 0.00501948 0.00125479 0 0.00125479 0.00501948 0.011295 0.0200828 0.0313852 0.0452049 0.0615452 0.0804103 0.101805 0.125734 0.152204 0.181221 0.212792 0.246926 0.283631 0.322916 0.364792 0.409269 0.456358 0.506072 0.558424 0.613427 0.671096 0.731447 0.794495 0.860258 0.928753 1 1 1 1 1 1 1 1 1 1 0.928753 0.860258 0.794495 0.731447 0.671096 0.613427 0.558424 0.506072 0.456358 0.409269 0.364792 0.322916 0.283631 0.246926 0.212792 0.181221 0.152204 0.125734 0.101805 0.0804103 0.0615452 0.0452049 0.0313852 0.0200828 0.011295 0.00501948 0.00125479 0 0.00125479 0.00501948 0.011295 0.0200828 0.0313852 0.0452049 0.0615452 0.0804103 0.101805 0.125734 0.152204 0.181221 0.212792 0.246926 0.283631 0.322916 0.364792 0.409269 0.456358 0.506072 0.558424 0.613427 0.671096 0.731447 0.794495 0.860258 0.928753 1 1 1 1 1 1 1 1 1 1 0.928753 0.860258 0.794495 0.731447 0.671096 0.613427 0.558424 0.506072 0.456358 0.409269 0.364792 0.322916 0.283631 0.246926 0.212792 0.181221 0.152204 0.125734 0.101805 0.0804103 0.0615452 0.0452049 0.0313852 0.0200828 0.011295 0.00501948 0.00125479 0 0.00125479 0.00501948 0.011295 0.0200828 0.0313852 0.0452049 0.0615452 0.0804103 0.101805 0.125734 0.152204 0.181221 0.212792 0.246926 0.283631 0.322916 0.364792 0.409269 0.456358 0.506072 0.558424 0.613427 0.671096 0.731447 0.794495 0.860258 0.928753 1 1 1 1 1"/>
    <material name="foam" rgba="0.78 0.8 0.82 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0.1 -0.43 1.2" dir="0 0 -1" directional="true"/>
    <camera name="overview" pos="0.115 -0.43 1.1" xyaxes="0 -1 0 1 0 0"/>
    <geom name="surface" type="hfield" hfield="surface" pos="0.115 -0.43 0.04500001" material="foam"/>
    <body name="object" pos="-0.025 -0.33 0.0526842" quat="0.9987161 0 0.05065729 0">
      <freejoint name="object"/>
      <inertial pos="0 0 0.025" mass="0.126" fullinertia="7.665e-05 7.665e-05 0.0001008 0 0 0"/>
      <geom name="circle_part0" type="cylinder" size="0.04 0.025" pos="0 0 0.025" rgba="0.2 0.65 0.3 1"/>
      <geom name="foot0" type="sphere" group="3" size="0.005" pos="-8.415885e-05 -0.0001090699 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot1" type="sphere" group="3" size="0.005" pos="0.01206503 0.0260348 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot2" type="sphere" group="3" size="0.005" pos="0.02595036 -0.01183747 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot3" type="sphere" group="3" size="0.005" pos="-0.02578012 0.01260947 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot4" type="sphere" group="3" size="0.005" pos="0.009675509 -0.02692763 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot5" type="sphere" group="3" size="0.005" pos="-0.0270209 -0.009123585 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot6" type="sphere" group="3" size="0.005" pos="0.02654298 0.01014512 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot7" type="sphere" group="3" size="0.005" pos="-0.00944628 0.02668897 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot8" type="sphere" group="3" size="0.005" pos="-0.01251246 -0.02575409 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="notch" class="visual" type="box" pos="0.034 0 0.05" size="0.006 0.0015 0.0005" rgba="0.05 0.05 0.05 1"/>
    </body>
    <body name="sensor" mocap="true" pos="-0.085 -0.33 0.0845312" quat="0 -0.7071068 -0 -0.7071068">
      <geom name="tip" type="sphere" size="0.02" rgba="0.1 0.1 0.1 1"/>
      <geom name="skin_base" class="visual" type="cylinder" fromto="0 0 0 0 0 -0.02" size="0.02" rgba="0.1 0.1 0.1 1"/>
      <geom name="housing" class="visual" type="cylinder" fromto="0 0 -0.02 0 0 -0.08" size="0.022" rgba="0.9 0.9 0.9 1"/>
      <geom name="mount" class="visual" type="box" pos="0.06 0 -0.09" size="0.06 0.022 0.008" rgba="0.3 0.3 0.35 1"/>
      <geom name="flange" class="visual" type="cylinder" fromto="0.12 0 -0.09 0.14 0 -0.09" size="0.032" rgba="0.6 0.6 0.65 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="tip_circle_part0" geom1="tip" geom2="circle_part0" condim="4" margin="0" gap="0" friction="0.3 0.3 0.005 0.0001 0.0001" solref="0.045 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot0_surface" geom1="surface" geom2="foot0" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot1_surface" geom1="surface" geom2="foot1" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot2_surface" geom1="surface" geom2="foot2" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot3_surface" geom1="surface" geom2="foot3" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot4_surface" geom1="surface" geom2="foot4" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot5_surface" geom1="surface" geom2="foot5" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot6_surface" geom1="surface" geom2="foot6" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot7_surface" geom1="surface" geom2="foot7" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot8_surface" geom1="surface" geom2="foot8" condim="3" margin="0" gap="0" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
  </contact>
</mujoco>
