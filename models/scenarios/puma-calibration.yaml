# Castano & Hutchinson, section 3: the PUMA 560 carries its tool centre through
# 20 non-coplanar positions spread over the camera's view; at each it dwells while
# the camera samples the marker; CH eq. 9-12 then give H, V, a, C_H, C_V, C_a.
kind: puma-calibration
description: Castano & Hutchinson section 3 - calibrate the fixed camera from 20 tool positions (SVD least squares, eq. 9-12)
robot:
  model: puma560
  preset: toolbox
  # Tool centre on the camera's axis 1.65 m away, tool pointing down.
  q0_deg: [16.5, 38.34, -182.65, 0.0, -35.69, 0.0]
  viscous_friction: true
  coulomb_friction: false
  torque_limits: false
camera:
  preset: puma-oblique
# Chosen: roots -20 and -80 1/s on every joint, as for the planar arm.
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
simulation:
  camera: rendered
  sampling: multirate
