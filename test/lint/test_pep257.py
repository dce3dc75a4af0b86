"""ament_pep257 on the package's docstrings (as ros2/examples ship it)."""
import pathlib

from ament_pep257.main import main
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PATHS = ('wmr_sim', 'wmr_adp_control', 'test', 'launch', 'setup.py')


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=[str(ROOT / p) for p in PATHS])
    assert rc == 0, 'Found code style errors / warnings'
