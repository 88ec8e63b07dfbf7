<!-- cross_road scene: a street with a crosswalk, a pedestrian traffic light that cycles red/green,
     and a pedestrian (a mocap body the firmware walks). Units: m, s.
     The road runs along x, y in [-3, 3]; sidewalks at y in [-5, -3] (near) and [3, 5] (far); the
     crosswalk spans x in [-1.5, 1.5]; the light stands on the far side facing the near side. -->
<mujoco model="cross_road">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.002"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048" offsamples="0"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4" specular="0.05 0.05 0.05"/>
  </visual>
  <asset>
    <material name="lamp" emission="0.9"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 20" dir="0.2 0.3 -1" directional="true" castshadow="false"
           diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <geom name="ground" type="plane" size="20 20 4" rgba="0.35 0.45 0.30 1"/>
    <geom name="road" type="box" size="12 3 0.005" pos="0 0 0.005" rgba="0.22 0.22 0.24 1"/>
    <geom name="walk_near" type="box" size="12 1 0.075" pos="0 -4 0.075" rgba="0.62 0.62 0.60 1"/>
    <geom name="walk_far" type="box" size="12 1 0.075" pos="0 4 0.075" rgba="0.62 0.62 0.60 1"/>
    <geom name="stripe0" type="box" size="0.2 2.9 0.003" pos="-1.2 0 0.011" rgba="0.92 0.92 0.9 1"/>
    <geom name="stripe1" type="box" size="0.2 2.9 0.003" pos="-0.6 0 0.011" rgba="0.92 0.92 0.9 1"/>
    <geom name="stripe2" type="box" size="0.2 2.9 0.003" pos="0 0 0.011" rgba="0.92 0.92 0.9 1"/>
    <geom name="stripe3" type="box" size="0.2 2.9 0.003" pos="0.6 0 0.011" rgba="0.92 0.92 0.9 1"/>
    <geom name="stripe4" type="box" size="0.2 2.9 0.003" pos="1.2 0 0.011" rgba="0.92 0.92 0.9 1"/>
    <!-- traffic light: pole, housing, red lamp above green lamp (colours set at run time) -->
    <geom name="pole" type="cylinder" size="0.07 1.3" pos="2.2 3.4 1.4" rgba="0.2 0.2 0.2 1"/>
    <geom name="housing" type="box" size="0.32 0.15 0.65" pos="2.2 3.4 3.3" rgba="0.1 0.1 0.1 1"/>
    <geom name="lamp_red" type="sphere" size="0.24" pos="2.2 3.25 3.63" material="lamp" rgba="1 0.1 0.1 1"/>
    <geom name="lamp_green" type="sphere" size="0.24" pos="2.2 3.25 2.97" material="lamp" rgba="0.1 1 0.2 1"/>
    <!-- backdrop: a wall of houses and sky behind the far side, so that no frame shows black -->
    <geom name="backdrop" type="box" size="20 0.1 10" pos="0 16 5" rgba="0.62 0.72 0.82 1"/>
    <geom name="houses" type="box" size="20 0.1 2" pos="0 15.5 2" rgba="0.55 0.45 0.40 1"/>
    <!-- the pedestrian: moved kinematically by the firmware (mocap) -->
    <body name="pedestrian" mocap="true" pos="-3.5 -4.2 0.15">
      <geom name="ped_legs" type="capsule" fromto="0 0 0.1 0 0 0.8" size="0.14" rgba="0.15 0.15 0.3 1"
            contype="0" conaffinity="0"/>
      <geom name="ped_torso" type="capsule" fromto="0 0 0.9 0 0 1.4" size="0.2" rgba="0.1 0.35 0.75 1"
            contype="0" conaffinity="0"/>
      <geom name="ped_head" type="sphere" size="0.13" pos="0 0 1.68" rgba="0.85 0.7 0.55 1"
            contype="0" conaffinity="0"/>
    </body>
    <!-- street camera: from the near side, looking across the road at the crossing and the light -->
    <camera name="street" pos="0.5 -11 3.0" xyaxes="1 0 0 0 1.7 11" fovy="42"/>
  </worldbody>
</mujoco>
