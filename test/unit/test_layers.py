"""
The layout's rules (DESIGN 1), checked on the code's own imports.

One-way layers, no cycles, no imports hidden in function bodies, modules of one role (at most
450 lines), and a simulator that stands without the controller package.
"""
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import import_rules

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_tree_keeps_the_import_rules():
    assert import_rules.violations(ROOT) == []


def test_every_module_is_in_a_layer_and_the_nodes_are_leaves():
    edges, _, _ = import_rules.import_graph(ROOT)
    layers = {m: import_rules.layer_of(m) for m in edges}
    assert layers['wmr_sim.model'] == 'sim.core'
    assert layers['wmr_sim.ros.messages'] == 'sim.ros'
    assert layers['wmr_adp_control.controllers.dob_adp'] == 'ctl.core'
    assert layers['wmr_adp_control.ros.controller_node'] == 'ctl.node'
    nodes = [m for m, layer in layers.items() if layer.endswith('.node')]
    assert len(nodes) == 6
    assert layers['wmr_adp_control.ros.viewer_node'] == 'ctl.node'
    assert layers['wmr_adp_control.live.scene'] == 'ctl.live'
    assert not [(m, t) for m, ts in edges.items() for t in ts if t in nodes]


def test_no_module_holds_more_than_450_lines():
    assert import_rules.long_modules(ROOT) == []


def _write(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


def test_the_checker_finds_each_kind_of_violation(tmp_path):
    """The rules can fail: a synthetic tree with one violation of each kind."""
    _write(tmp_path, {
        'wmr_sim/__init__.py': '',
        'wmr_sim/model.py': 'import math\n',
        'wmr_sim/bad.py': 'from wmr_adp_control import core\n',        # upwards
        'wmr_adp_control/__init__.py': '',
        'wmr_adp_control/core.py': 'from wmr_sim import model\n',       # fine
        'wmr_adp_control/a.py': 'from wmr_adp_control import b\n',
        'wmr_adp_control/b.py': 'import wmr_adp_control.a\n',           # cycle a <-> b
        'wmr_adp_control/pure.py': 'import rclpy\n',                    # ROS in a pure layer
        'wmr_adp_control/hidden.py': """
            def f():
                from wmr_adp_control import core
                return core
            """,
        'wmr_adp_control/tools/__init__.py': '',
        'wmr_adp_control/tools/cli.py': 'from wmr_adp_control import core\nimport rclpy\n',
        'wmr_adp_control/up.py': 'from wmr_adp_control.tools import cli\n',   # into tools
    })
    found = import_rules.violations(tmp_path)
    assert found == [
        'wmr_adp_control.pure (ctl.core, pure) imports the ROS runtime: rclpy',
        'wmr_adp_control.up (ctl.core) imports wmr_adp_control.tools.cli (tools)',
        'wmr_sim.bad (sim.core) imports wmr_adp_control.core (ctl.core)',
        'wmr_adp_control.hidden:3 imports wmr_adp_control.core inside a function',
        'import cycle: wmr_adp_control.a <-> wmr_adp_control.b',
    ], found
    (tmp_path / 'wmr_sim' / 'long.py').write_text('x = 1\n' * 451)
    assert import_rules.long_modules(tmp_path) == ['wmr_sim.long (451 lines)']


def test_the_simulator_stands_without_the_controller_package(tmp_path):
    """
    A copy of wmr_sim alone imports, the plant node included, without wmr_adp_control.

    wmr_sim copied alone: its modules, the plant node included, import, and none of them
    reaches for wmr_adp_control (which is not on the path).
    """
    shutil.copytree(ROOT / 'wmr_sim', tmp_path / 'wmr_sim',
                    ignore=shutil.ignore_patterns('__pycache__'))
    names = sorted(m for m in import_rules.modules(ROOT, ['wmr_sim']))
    code = textwrap.dedent(f"""
        import importlib, importlib.util, sys
        assert importlib.util.find_spec('wmr_adp_control') is None, 'controller on the path'
        import wmr_sim
        from wmr_sim import plant_node
        for name in {names!r}:
            importlib.import_module(name)
        assert not [m for m in sys.modules if m.startswith('wmr_adp_control')]
        print('standalone', len({names!r}))
        """)
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    r = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f'standalone {len(names)}' in r.stdout
