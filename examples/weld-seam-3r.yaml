# A planar 3R arm with a torch (tool point 0.15 m along the last link) welding a straight
# seam between two pipes.  It tracks x and y only, so the arm is redundant (M = 3 > N = 2):
# many joint paths follow the seam, and the planner picks a safe one.
name: weld-seam-3r
robot:
  name: planar-3r-torch
  dh: standard
  angle_unit: deg
  link_radius: [0.03, 0.025, 0.02, 0.01]   # cylispheres: upper arm, forearm, wrist, torch
  tool: [0.15, 0.0, 0.0]
  links:
    - {a: 0.45, limits: [-170, 170]}
    - {a: 0.35, limits: [-150, 150]}
    - {a: 0.10, limits: [-120, 120]}
task: [x, y]
path:
  points: [[0.55, -0.20], [0.60, 0.25]]   # the seam, resampled at the controller's rate
  duration_s: 2.0
  update_rate_hz: 36                      # eq. 11: 72 knots, 1/36 s apart
obstacles:
  - {center: [0.25, 0.45, 0.0], radius: 0.10}
  - {center: [0.05, -0.55, 0.0], radius: 0.12}
safety_distance: 0.02
tolerance: 0.0005
