# A six-joint arm (a PUMA 560 described by a URDF: arm.urdf, written by cgaplan from the arm's
# D-H rows, one capsule per link) welds a straight seam on a table, next to an L-shaped
# fixture (a mesh).  The torch has a bent neck: its tip is 0.2 m out and 6 cm off the
# flange's axis, tilted 30 degrees.  The task is `axis`: the torch must point straight down
# at the seam, and its spin about that axis is left to the planner.  The weld runs at
# 20 mm/s along the seam; the timing keeps every joint within its limits.
#
#   cgaplan solve examples/weld-cell/weld-cell.yaml --report weld-cell.html --trajectory weld.json
name: weld-cell
robot:
  urdf: arm.urdf
  tip_link: flange
  tool: {xyz: [0.0, -0.06, 0.2039], rpy_deg: [30, 0, 0]}   # the torch, in the flange's frame
  velocity_limits: [2.0, 2.0, 2.0, 4.0, 4.0, 4.0]          # rad/s
  acceleration_limits: [4.0, 4.0, 4.0, 8.0, 8.0, 8.0]      # rad/s^2
task: axis
path:
  points: [[0.55, -0.15, 0.02], [0.55, 0.15, 0.02]]       # the seam, 2 cm above the table top
  samples: 60
  axis: [0, 0, -1]                                        # the torch points straight down
orientation_tolerance_deg: 0.5
between_knots_tolerance: 0.0005                           # the torch stays on the seam between knots too
between_knots_orientation_tolerance_deg: 0.5              # and pointing down
tool_speed: 0.02                                          # m/s along the seam
obstacles:
  - {box: {center: [0.55, 0.0, -0.10], size: [0.50, 0.90, 0.20]}}       # the table; its top is z = 0
  - {mesh: {file: fixture.stl, xyz: [0.55, 0.30, 0.0], rpy_deg: [0, 0, 90]}}   # the L-shaped fixture
  - {plane: {point: [0, 0, -0.20], normal: [0, 0, 1]}}                  # the floor
safety_distance: 0.01
tolerance: 0.0005
