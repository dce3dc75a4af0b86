"""
Shared pytest setup for wmr_adp_control.

At import time (before any test creates a ROS context or starts a subprocess) this keeps DDS
traffic on this host and gives the run its own ROS domain, so parallel runs and other ROS graphs
on the machine do not see each other. Subprocesses inherit both through os.environ.
"""

import os
import pathlib

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if not os.environ.get('ROS_DOMAIN_ID'):
    # 1..100: never the default domain 0, well inside the range Fast DDS maps to valid ports.
    os.environ['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 1)

PACKAGE_NAME = 'wmr_adp_control'
SOURCE_ROOT = pathlib.Path(__file__).resolve().parent.parent

# Set by `make test`: a package missing from the ament index is then a failure, not a skip.
REQUIRE_INSTALL_ENV = 'WMR_ADP_CONTROL_REQUIRE_INSTALL'


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'integration: runs ROS nodes or installed executables (needs a build)')
    config.addinivalue_line(
        'markers', 'soak: long-running test, deselected by default; run with `make soak`')
    for name in ('linter', 'flake8', 'pep257'):
        config.addinivalue_line('markers', f'{name}: a ROS lint test (test/lint)')


def pytest_collection_modifyitems(config, items):
    """
    Skip soak tests unless they are asked for by name (`-m soak`, as `make soak` does).

    pytest.ini's `-m "not soak"` is replaced by any later `-m`, and `-m integration` would
    otherwise start a 15-minute soak.
    """
    if 'soak' in (config.getoption('markexpr', '') or ''):
        return
    skip = pytest.mark.skip(reason='soak test: run with `make soak` (pytest -m soak)')
    for item in items:
        if item.get_closest_marker('soak') is not None:
            item.add_marker(skip)


def _not_available(reason):
    if os.environ.get(REQUIRE_INSTALL_ENV):
        pytest.fail(f'{reason} ({REQUIRE_INSTALL_ENV} is set)', pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope='session')
def not_available():
    """Call with a reason: skips, or fails when `make test` requires the build."""
    return _not_available


@pytest.fixture(scope='session')
def source_root():
    """Return the package's source tree (where package.xml is)."""
    return SOURCE_ROOT


@pytest.fixture(scope='session')
def install_prefix():
    """Return the colcon install prefix of wmr_adp_control, found through the ament index."""
    hint = ('build it (`make build`, or `colcon build`) and put the install on the path '
            '(`source install/setup.bash`; `make test` does both)')
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError as exc:
        _not_available(f'ament_index_python is not importable ({exc}); {hint}')
    try:
        return pathlib.Path(get_package_prefix(PACKAGE_NAME))
    except (PackageNotFoundError, OSError) as exc:
        _not_available(
            f'{PACKAGE_NAME} is not in the ament index (AMENT_PREFIX_PATH='
            f'{os.environ.get("AMENT_PREFIX_PATH", "")!r}: {exc}); {hint}')


@pytest.fixture(scope='session')
def installed_exe(install_prefix):
    """
    Return a lookup from an executable's name to its installed path.

    Call it as ``installed_exe(name)``. The path is where ``ros2 run`` looks; a test fails when
    the executable is missing.
    """
    def path(name):
        exe = install_prefix / 'lib' / PACKAGE_NAME / name
        if not exe.is_file():
            pytest.fail(f'{exe} not installed')
        return str(exe)
    return path


@pytest.fixture
def private_ros_domain(monkeypatch):
    """
    Give one test's processes a ROS domain of their own.

    The domain is in 1..100, where Fast DDS ports stay below the ephemeral range, and is not
    the run's: left-overs of other tests or other graphs on this host are far less likely to
    cross-talk.
    """
    import random

    run = os.environ.get('ROS_DOMAIN_ID', '')
    choices = [d for d in range(1, 101) if str(d) != run]
    domain = str(random.SystemRandom().choice(choices))
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    return domain


# --- ROS graph tests (the installed executables as processes; nodes_harness) ---------------------

@pytest.fixture
def domain():
    """Return this test's own ROS domain, drawn by nodes_harness.private_domain."""
    from nodes_harness import private_domain

    return private_domain()


@pytest.fixture
def launcher(install_prefix, tmp_path, domain):
    """Start installed executables in ``domain``; end what is still running in teardown."""
    from nodes_harness import Launcher

    launcher = Launcher(install_prefix, tmp_path, domain)
    yield launcher
    launcher.close()


@pytest.fixture
def probe(not_available, domain):
    """Yield a test-side rclpy node in ``domain``."""
    try:
        import rclpy  # noqa: F401
        from std_msgs.msg import Float64MultiArray  # noqa: F401
    except ImportError as exc:
        not_available(f'rclpy / messages not importable ({exc})')
    from nodes_harness import Probe

    p = Probe(domain=domain)
    yield p
    p.close()


@pytest.fixture
def config_file(install_prefix):
    """Return the installed default scenario (share/wmr_adp_control/config/wmr.yaml)."""
    path = install_prefix / 'share' / 'wmr_adp_control' / 'config' / 'wmr.yaml'
    assert path.is_file(), path
    return path
