"""The example cell in examples/ solves as the README says: a URDF arm welding a seam on a table
beside a mesh fixture, task axis, torch on the seam and pointing down between knots too."""

from pathlib import Path

import pytest

from cgaplan.api import plan

pytest.importorskip("yourdfpy")  # the cell's robot is a URDF
pytest.importorskip("coal")  # the fixture is a mesh, checked exactly

WELD = Path(__file__).resolve().parents[1] / "examples" / "weld-cell" / "weld-cell.yaml"


def test_the_weld_cell_solves_with_the_torch_on_the_seam_between_knots():
    result = plan(WELD, seed=0)
    assert result.success
    c = result.selected.criteria
    assert c.valid and c.collisions == 0 and c.dmin_swept_m > 0 and c.dmin_mesh_exact_m > 0
    assert c.max_deviation_between_knots_m <= 0.0005
    assert c.max_orientation_error_between_knots_deg <= 0.5
    assert c.between_knots_orientation_tolerance_deg == pytest.approx(0.5)
