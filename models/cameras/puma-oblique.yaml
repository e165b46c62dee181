# A camera for the Castano-Hutchinson cell. The paper gives none of its numbers:
# everything here is chosen, to be a plausible early-1990s CCD camera fixed in the
# workspace, 1.5-2 m from the robot, looking obliquely at the tool's working volume.
description: Chosen camera for the PUMA 560 cell, 1.7 m from the workspace, looking down and across it
assumed:
  - "512 x 480 pixels of 10 um with a 16 mm lens: fx = fy = 16 mm / 10 um = 1600 px (chosen)"
  - "principal point at the image centre (255.5, 239.5) in vservo's pixel-centre convention (chosen)"
  - "optical centre at (1.9, 0.6, 1.25) m, looking at (0.55, 0.0, 0.4) m: 1.70 m away, axis a = (-0.79, -0.35, -0.50), so a_x is clearly non-zero (chosen)"
  - "world +z appears upwards in the image (chosen)"
width: 512
height: 480
fx: 1600.0
fy: 1600.0
cx: 255.5
cy: 239.5
position: [1.9, 0.6, 1.25]
look_at: [0.55, 0.0, 0.4]
up: [0.0, 0.0, 1.0]
