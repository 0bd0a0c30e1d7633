# The PUMA 560 wrist centre along a polyline read from a CSV file (x, y, z per row).
name: puma-csv-path
robot: {builtin: puma560, link_radius: 0.04}
task: [x, y, z]
path: {csv: seam.csv, samples: 60}
obstacles:
  - {center: [0.1, 0.1, 0.7], radius: 0.1}
