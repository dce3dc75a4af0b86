"""The package is a valid ROS 2 ament_python package and installs where `ros2 run` looks."""

import configparser
import glob
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

PACKAGE_NAME = 'wmr_adp_control'

# Executable name -> entry point (DESIGN.md section 9). The contract other software relies on.
EXECUTABLES = {
    'plant': 'wmr_sim.plant_node:main',
    'plant_mujoco': 'wmr_sim.plant_node:main_mujoco',
    'trajectory': 'wmr_adp_control.ros.trajectory_node:main',
    'controller': 'wmr_adp_control.ros.controller_node:main',
    'recorder': 'wmr_adp_control.ros.recorder_node:main',
    'estimator': 'wmr_adp_control.ros.estimator_node:main',
    'viewer': 'wmr_adp_control.ros.viewer_node:main',
    'composed': 'wmr_adp_control.tools.composed:main',
    'demo': 'wmr_adp_control.tools.demo.cli:main',
    'report': 'wmr_adp_control.tools.report.cli:main',
    'simulate': 'wmr_adp_control.tools.simulate:main',
    'bench': 'wmr_adp_control.tools.bench.cli:main',
    'sweep': 'wmr_adp_control.tools.sweep.cli:main',
}


@pytest.fixture(scope='module')
def colcon(not_available):
    exe = shutil.which('colcon') or os.path.join(os.path.dirname(sys.executable), 'colcon')
    if not os.access(exe, os.X_OK):
        not_available('colcon is not installed (pip install -r requirements-dev.txt)')
    return exe


# --- source tree ---------------------------------------------------------------------------

def test_package_xml_validates(source_root):
    catkin_pkg_package = pytest.importorskip('catkin_pkg.package')
    warnings = []
    pkg = catkin_pkg_package.parse_package(str(source_root), warnings=warnings)
    pkg.validate()  # parse_package validates too; be explicit: colcon relies on it
    assert warnings == []
    assert pkg.package_format == 3
    assert pkg.name == PACKAGE_NAME
    assert pkg.version == '0.1.0'
    assert pkg.get_build_type() == 'ament_python'
    assert [str(lic) for lic in pkg.licenses] == ['Apache-2.0']
    assert pkg.maintainers and all(m.email for m in pkg.maintainers)
    exec_deps = {d.name for d in pkg.exec_depends}
    assert {'rclpy', 'std_msgs', 'nav_msgs', 'sensor_msgs', 'geometry_msgs', 'trajectory_msgs',
            'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces',
            'ament_index_python'} <= exec_deps
    # The launch files' own (all in ros-base); no GUI, no simulator, no ros2_control: a
    # robot computer's `rosdep install` must not pull those in (DESIGN 18).
    assert {'launch', 'launch_ros', 'robot_state_publisher'} <= exec_deps
    assert not exec_deps & {'rviz2', 'gz_ros2_control', 'controller_manager',
                            'joint_state_broadcaster', 'effort_controllers'}


def test_setup_cfg_puts_scripts_where_ros2_run_looks(source_root):
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(source_root / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{PACKAGE_NAME}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{PACKAGE_NAME}'


def test_colcon_identifies_ros_ament_python(source_root, colcon, tmp_path):
    result = subprocess.run(
        [colcon, '--log-base', str(tmp_path / 'log'), 'list', '--base-paths', '.'],
        cwd=source_root, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    rows = [line.split('\t') for line in result.stdout.splitlines() if line.strip()]
    # Exactly one package: a crawl into a venv or an install would list the ROS packages too.
    assert rows == [[PACKAGE_NAME, '.', '(ros.ament_python)']], result.stdout


# --- install (needs `make build` / colcon build + install on the path) ---------------------

def test_ament_index_marker_and_package_xml_installed(install_prefix):
    share = install_prefix / 'share'
    assert (share / 'ament_index/resource_index/packages' / PACKAGE_NAME).is_file()
    assert (share / PACKAGE_NAME / 'package.xml').is_file()


@pytest.mark.parametrize('name', sorted(EXECUTABLES))
def test_executable_installed_where_ros2_run_looks(install_prefix, name):
    path = install_prefix / 'lib' / PACKAGE_NAME / name
    assert path.is_file(), f'{path} missing (setup.cfg install_scripts?)'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    with open(path, encoding='utf-8') as f:
        shebang = f.readline()
    assert shebang.startswith('#!') and 'python' in shebang, shebang


def test_entry_points_match_contract(install_prefix):
    found = glob.glob(str(
        install_prefix / 'lib' / 'python*' / 'site-packages' / f'{PACKAGE_NAME}-*.egg-info'
        / 'entry_points.txt'))
    assert len(found) == 1, found
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(found[0])
    scripts = {k: v.replace(' ', '') for k, v in cfg['console_scripts'].items()}
    assert scripts == EXECUTABLES


def _installed_data(source_root, install_prefix, pattern):
    share = install_prefix / 'share' / PACKAGE_NAME
    for src in sorted(source_root.glob(pattern)):
        dst = share / src.relative_to(source_root)
        assert dst.is_file(), f'{src.name} not installed at {dst}'
        assert dst.read_bytes() == src.read_bytes(), f'{dst} is stale: rebuild'


def test_config_files_installed(source_root, install_prefix):
    assert (install_prefix / 'share' / PACKAGE_NAME / 'config').is_dir()
    _installed_data(source_root, install_prefix, 'config/*.yaml')
    _installed_data(source_root, install_prefix, 'config/scenarios/*.yaml')
    _installed_data(source_root, install_prefix, 'config/foxglove/*.json')


def test_launch_files_installed(source_root, install_prefix):
    _installed_data(source_root, install_prefix, 'launch/*.py')


def test_description_files_installed(source_root, install_prefix):
    # Where the launch files and the URDF's $(find wmr_adp_control) look (DESIGN 18).
    for pattern in ('description/urdf/*.urdf', 'description/config/*.yaml', 'rviz/*.rviz'):
        assert list(source_root.glob(pattern)), pattern
        _installed_data(source_root, install_prefix, pattern)


def test_python_packages_installed(install_prefix):
    site = glob.glob(str(install_prefix / 'lib' / 'python*' / 'site-packages'))
    assert len(site) == 1, site
    for pkg in ('wmr_adp_control', 'wmr_adp_control/tools', 'wmr_sim'):
        assert (pathlib.Path(site[0]) / pkg / '__init__.py').is_file(), pkg
    assert not (pathlib.Path(site[0]) / 'test').exists(), 'tests must not be installed'
