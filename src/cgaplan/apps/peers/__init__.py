"""Other planners run on cgaplan's problems, judged by cgaplan's own criteria.

:mod:`.urdf_export` writes a robot as a URDF (no extra dependency); :mod:`.drake_ik`
is Drake's per-waypoint inverse kinematics with a minimum-distance constraint
(``pip install 'cgaplan[peers]'``), and :mod:`.drake_process` runs it once as a
whole process, for the benchmark.  Importing this package imports neither Drake
nor numba.
"""
