<!-- red_blocks scene: a table, a 4-joint arm with a wrist camera, a pool of 16 blocks, bin B.
     Units: m, kg, s, rad. The table top is at z = 0.40; the arm's base stands at the origin.
     Blocks not in play are parked on the floor behind the arm, out of every camera's view; the
     simulator moves them onto the table (scene set-up, disturbance) and colours them red or
     yellow at run time. The gripper grasps by the weld constraints grasp0..grasp15, which the
     firmware toggles (m->eq_active) with the relative pose set at the moment of the grasp. -->
<mujoco model="red_blocks">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048" offsamples="0"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
  </visual>
  <default>
    <joint damping="15" armature="0.1"/>
    <position kp="300"/>
    <default class="arm">
      <geom contype="0" conaffinity="0" rgba="0.35 0.37 0.42 1" density="400"/>
    </default>
    <default class="block">
      <geom type="box" size="0.025 0.025 0.025" mass="0.06" rgba="0.85 0.1 0.1 1" friction="1 0.01 0.001"/>
    </default>
  </default>
  <worldbody>
    <light name="sun" pos="0.4 0.3 2.5" dir="0 0 -1" directional="true" castshadow="false"
           diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <geom name="floor" type="plane" size="3 3 0.5" rgba="0.30 0.31 0.33 1"/>
    <!-- table: top surface at z = 0.40, x in [0.20, 0.90], y in [-0.45, 0.45] -->
    <body name="table" pos="0.55 0 0">
      <geom name="table_top" type="box" size="0.35 0.45 0.02" pos="0 0 0.38" rgba="0.62 0.56 0.48 1"/>
      <geom type="box" size="0.02 0.02 0.18" pos=" 0.31  0.41 0.18" rgba="0.4 0.35 0.3 1"/>
      <geom type="box" size="0.02 0.02 0.18" pos="-0.31  0.41 0.18" rgba="0.4 0.35 0.3 1"/>
      <geom type="box" size="0.02 0.02 0.18" pos=" 0.31 -0.41 0.18" rgba="0.4 0.35 0.3 1"/>
      <geom type="box" size="0.02 0.02 0.18" pos="-0.31 -0.41 0.18" rgba="0.4 0.35 0.3 1"/>
    </body>
    <!-- bin B, off the table: inner floor at z = 0.30, inner x in [0.15, 0.35], y in [-0.85, -0.65] -->
    <body name="bin" pos="0.25 -0.75 0">
      <geom name="bin_floor" type="box" size="0.12 0.12 0.01" pos="0 0 0.29" rgba="0.2 0.3 0.6 1"/>
      <geom type="box" size="0.12 0.01 0.05" pos="0  0.11 0.35" rgba="0.2 0.3 0.6 1"/>
      <geom type="box" size="0.12 0.01 0.05" pos="0 -0.11 0.35" rgba="0.2 0.3 0.6 1"/>
      <geom type="box" size="0.01 0.12 0.05" pos=" 0.11 0 0.35" rgba="0.2 0.3 0.6 1"/>
      <geom type="box" size="0.01 0.12 0.05" pos="-0.11 0 0.35" rgba="0.2 0.3 0.6 1"/>
      <geom type="cylinder" size="0.03 0.14" pos="0 0 0.14" rgba="0.25 0.25 0.25 1"/>
    </body>
    <!-- overhead camera: looks straight down at the table; image right = world -y, image up = world +x -->
    <camera name="overhead" pos="0.55 0 1.30" xyaxes="0 -1 0 1 0 0" fovy="50"/>
    <!-- the arm: yaw j0, shoulder j1, elbow j2, wrist j3 (pitch joints about the local y axis);
         shoulder at z = 0.55, links 0.45 and 0.45, tool tip 0.12 beyond the wrist joint -->
    <body name="base" pos="0 0 0.40">
      <geom class="arm" type="cylinder" size="0.08 0.05" pos="0 0 0.05"/>
      <geom class="arm" type="cylinder" size="0.05 0.20" pos="0 0 -0.20"/>
      <body name="turret" pos="0 0 0.10">
        <joint name="j0" axis="0 0 1" range="-3.1 3.1"/>
        <geom class="arm" type="cylinder" size="0.06 0.025" pos="0 0 0.025"/>
        <body name="upper" pos="0 0 0.05">
          <joint name="j1" axis="0 1 0" range="-2.2 2.2"/>
          <geom class="arm" type="capsule" fromto="0 0 0 0 0 0.45" size="0.03"/>
          <body name="fore" pos="0 0 0.45">
            <joint name="j2" axis="0 1 0" range="-2.8 2.8"/>
            <geom class="arm" type="capsule" fromto="0 0 0 0 0 0.45" size="0.025"/>
            <body name="hand" pos="0 0 0.45">
              <joint name="j3" axis="0 1 0" range="-3.0 3.0"/>
              <geom class="arm" type="capsule" fromto="0 0 0 0 0 0.05" size="0.02"/>
              <geom class="arm" type="box" size="0.045 0.015 0.008" pos="0 0 0.06"/>
              <geom class="arm" type="box" size="0.004 0.010 0.025" pos=" 0.038 0 0.095" rgba="0.2 0.2 0.22 1"/>
              <geom class="arm" type="box" size="0.004 0.010 0.025" pos="-0.038 0 0.095" rgba="0.2 0.2 0.22 1"/>
              <site name="tip" pos="0 0 0.12" size="0.005"/>
              <!-- wrist camera on the tool axis, looking along the hand's +z (down when the tool is vertical) -->
              <camera name="wrist" pos="0 0 0.07" quat="0 1 0 0" fovy="60"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!-- block pool -->
    <body name="block0" pos="-1.60 -0.60 0.02">
      <freejoint name="block0"/>
      <geom name="block0" class="block"/>
    </body>
    <body name="block1" pos="-1.72 -0.60 0.02">
      <freejoint name="block1"/>
      <geom name="block1" class="block"/>
    </body>
    <body name="block2" pos="-1.84 -0.60 0.02">
      <freejoint name="block2"/>
      <geom name="block2" class="block"/>
    </body>
    <body name="block3" pos="-1.96 -0.60 0.02">
      <freejoint name="block3"/>
      <geom name="block3" class="block"/>
    </body>
    <body name="block4" pos="-1.60 -0.48 0.02">
      <freejoint name="block4"/>
      <geom name="block4" class="block"/>
    </body>
    <body name="block5" pos="-1.72 -0.48 0.02">
      <freejoint name="block5"/>
      <geom name="block5" class="block"/>
    </body>
    <body name="block6" pos="-1.84 -0.48 0.02">
      <freejoint name="block6"/>
      <geom name="block6" class="block"/>
    </body>
    <body name="block7" pos="-1.96 -0.48 0.02">
      <freejoint name="block7"/>
      <geom name="block7" class="block"/>
    </body>
    <body name="block8" pos="-1.60 -0.36 0.02">
      <freejoint name="block8"/>
      <geom name="block8" class="block"/>
    </body>
    <body name="block9" pos="-1.72 -0.36 0.02">
      <freejoint name="block9"/>
      <geom name="block9" class="block"/>
    </body>
    <body name="block10" pos="-1.84 -0.36 0.02">
      <freejoint name="block10"/>
      <geom name="block10" class="block"/>
    </body>
    <body name="block11" pos="-1.96 -0.36 0.02">
      <freejoint name="block11"/>
      <geom name="block11" class="block"/>
    </body>
    <body name="block12" pos="-1.60 -0.24 0.02">
      <freejoint name="block12"/>
      <geom name="block12" class="block"/>
    </body>
    <body name="block13" pos="-1.72 -0.24 0.02">
      <freejoint name="block13"/>
      <geom name="block13" class="block"/>
    </body>
    <body name="block14" pos="-1.84 -0.24 0.02">
      <freejoint name="block14"/>
      <geom name="block14" class="block"/>
    </body>
    <body name="block15" pos="-1.96 -0.24 0.02">
      <freejoint name="block15"/>
      <geom name="block15" class="block"/>
    </body>
    <!-- difficulty-level distractors (--level, docs/sim.md): seen by the cameras only (no
         contacts, not blocks of the pool, never in the truth); parked inside parked blocks until placed
         (far away they would grow the model's extent, and with it the cameras' near plane) -->
    <body name="distractors" pos="0 0 0">
      <geom name="distract0" type="box" size="0.025 0.025 0.025" pos="-1.60 -0.60 0.02" contype="0" conaffinity="0" rgba="0.95 0.4 0.05 1"/>
      <geom name="distract1" type="box" size="0.025 0.025 0.025" pos="-1.72 -0.60 0.02" contype="0" conaffinity="0" rgba="1 0.62 0.05 1"/>
      <geom name="distract2" type="box" size="0.025 0.025 0.025" pos="-1.84 -0.60 0.02" contype="0" conaffinity="0" rgba="0.95 0.4 0.05 1"/>
      <geom name="distract_edge" type="box" size="0.20 0.012 0.015" pos="-1.78 -0.48 0.02" contype="0" conaffinity="0" rgba="0.85 0.1 0.1 1"/>
    </body>
  </worldbody>
  <equality>
    <weld name="grasp0" body1="hand" body2="block0" active="false" solref="0.01 1"/>
    <weld name="grasp1" body1="hand" body2="block1" active="false" solref="0.01 1"/>
    <weld name="grasp2" body1="hand" body2="block2" active="false" solref="0.01 1"/>
    <weld name="grasp3" body1="hand" body2="block3" active="false" solref="0.01 1"/>
    <weld name="grasp4" body1="hand" body2="block4" active="false" solref="0.01 1"/>
    <weld name="grasp5" body1="hand" body2="block5" active="false" solref="0.01 1"/>
    <weld name="grasp6" body1="hand" body2="block6" active="false" solref="0.01 1"/>
    <weld name="grasp7" body1="hand" body2="block7" active="false" solref="0.01 1"/>
    <weld name="grasp8" body1="hand" body2="block8" active="false" solref="0.01 1"/>
    <weld name="grasp9" body1="hand" body2="block9" active="false" solref="0.01 1"/>
    <weld name="grasp10" body1="hand" body2="block10" active="false" solref="0.01 1"/>
    <weld name="grasp11" body1="hand" body2="block11" active="false" solref="0.01 1"/>
    <weld name="grasp12" body1="hand" body2="block12" active="false" solref="0.01 1"/>
    <weld name="grasp13" body1="hand" body2="block13" active="false" solref="0.01 1"/>
    <weld name="grasp14" body1="hand" body2="block14" active="false" solref="0.01 1"/>
    <weld name="grasp15" body1="hand" body2="block15" active="false" solref="0.01 1"/>
  </equality>
  <actuator>
    <position name="a0" joint="j0" ctrlrange="-3.1 3.1"/>
    <position name="a1" joint="j1" ctrlrange="-2.2 2.2"/>
    <position name="a2" joint="j2" ctrlrange="-2.8 2.8"/>
    <position name="a3" joint="j3" ctrlrange="-3.0 3.0"/>
  </actuator>
</mujoco>
