"""The 3D scenes' result files say what they hold (the checks of test_results_units.py, on another worker)."""

import pytest
from test_results_units import check_scene, scenes


@pytest.mark.parametrize("name", scenes(3))
def test_result_file_units_match_the_scene(name, tmp_path):
    check_scene(name, tmp_path)
