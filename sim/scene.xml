<!--
  Static part of every taskdsl simulation scene: look, light, floor and cameras.
  taskdsl.sim.scene loads this file, attaches the robot from the spec's own URDF at the
  world origin (the same file Pinocchio reads, never a copy) and adds what the spec's
  scene: section describes (tool, obstacles, actuators, armature, timestep).
-->
<mujoco model="taskdsl_scene">
  <visual>
    <global offwidth="1280" offheight="720" azimuth="150" elevation="-20"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.85 0.88 0.92" rgb2="0.55 0.6 0.68" width="256" height="256"/>
    <texture name="floor_grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.72 0.72 0.7" width="512" height="512" mark="edge" markrgb="0.6 0.6 0.6"/>
    <material name="floor" texture="floor_grid" texrepeat="8 8"/>
    <!-- Materials the scene builder assigns to obstacles, the tool and the robot links. -->
    <material name="obstacle" rgba="0.55 0.42 0.3 0.55"/>
    <material name="tool" rgba="0.9 0.3 0.1 1"/>
    <material name="robot" rgba="0.95 0.55 0.1 1"/>
  </asset>
  <worldbody>
    <!-- No shadows and no floor reflection: on a CPU renderer (llvmpipe) they triple the
         time per video frame. -->
    <light name="key" pos="1.5 -1.5 2.5" dir="-0.5 0.5 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <light name="fill" pos="-1.5 1.0 2.0" dir="0.5 -0.3 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <!-- The floor is visual and collides with the robot (contype 0 / conaffinity 1, as
         every obstacle: see taskdsl.sim.scene for the collision groups). -->
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" contype="0" conaffinity="1"/>
    <!-- "overview" looks at the arm and the workspace in front of it (+x) from the -y side,
         so that obstacles on the +x side do not hide the tool; "front" looks from +x. -->
    <camera name="overview" pos="0.9 -1.7 1.1" xyaxes="0.956 0.292 0 -0.102 0.333 0.937"/>
    <camera name="front" pos="1.6 -0.9 0.9" xyaxes="0.643 0.766 0 -0.224 0.188 0.956"/>
  </worldbody>
</mujoco>
