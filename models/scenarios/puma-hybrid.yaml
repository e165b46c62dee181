# Castano & Hutchinson, section 5: calibrate (section 3), position the tool centre
# open loop on the projection ray of (I*, J*) at distance d* (eq. 15), close the
# hybrid loop - I, J by vision, d by the joint encoders (eq. 18) - and move the tool
# 0.25 m along the ray and back while (I*, J*) is held.
kind: puma-hybrid
description: Castano & Hutchinson section 5 - calibrate, position open loop, close the hybrid vision/position loop, move along the ray
robot:
  model: puma560
  preset: toolbox
  q0_deg: [16.5, 38.34, -182.65, 0.0, -35.69, 0.0]
  viscous_friction: true
  coulomb_friction: false
  torque_limits: false
camera:
  preset: puma-oblique
inner_loop:
  Kp: [1600.0, 1600.0, 1600.0, 1600.0, 1600.0, 1600.0]
  Kv: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
timing:
  T_c: 0.0025
  T_v: 0.05
calibration:
  points: 20
  distance_m: 1.65
  depth_range_m: 0.3
  image_margin_px: 40.0
  move_s: 1.0
  dwell_s: 0.4
  noise_px: 0.0
  seed: 0
# The controller's kinematic model is off by a few tenths of a degree at the
# encoders and a millimetre or two in the links (CH section 5: "kinematic errors").
kinematic_error:
  joint_offsets_deg: [0.3, -0.25, 0.3, 0.4, -0.3, 0.2]
  joint_origin_offsets_m:
    - [0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0]
    - [0.002, 0.0, 0.0]
    - [0.0, -0.002, 0.0]
    - [0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0]
# CH section 5 lists three reasons why open-loop positioning misses: kinematic error,
# calibration error, camera-model error. The kinematic error above is absorbed by the
# calibration almost entirely (the 11 linear parameters fit any locally affine
# distortion of the workspace: it alone leaves ~0.1 px), so the controller's
# calibration is also deliberately off, as if from an earlier, noisier calibration:
# turned 0.12 / -0.1 / 0.3 deg about the camera's x / y / z axes and 2 mm / 1 mm / 1 cm
# off in its centre. The open loop then misses by about 5 px; the closed loop removes it.
hybrid:
  calibration_error:
    rotation_deg: [0.12, -0.1, 0.3]
    translation_m: [0.002, -0.001, 0.01]
  target_px: [300.0, 200.0]
  distance_m: 1.6
  gain: 4.0
  orientation_gain: 4.0
  tolerance_px: 0.5
  tolerance_m: 0.001
  open_loop_s: 2.0
  settle_s: 3.0
  ray_travel_m: 0.25
  ray_duration_s: 6.0
  damping: 0.02
simulation:
  camera: rendered
  sampling: multirate
