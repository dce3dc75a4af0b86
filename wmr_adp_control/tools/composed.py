"""
``composed``: several of the package's nodes in one process, on one executor (DESIGN 23).

``composed --nodes plant trajectory controller --ros-args --params-file wmr.yaml`` runs the
same node classes that ``plant``, ``trajectory`` and ``controller`` run, with the same
parameters (each node reads its own section of the params file by its name), in one rclpy
context: one DDS participant, so messages between them never leave the process, and one
executor (rclpy's EventsExecutor unless ``--executor single``) instead of three processes
each waking up for every message. The policy of start-up and shutdown is that of each node's
own executable (:func:`wmr_sim.ros.node_runner.run_nodes`): exit code 0 on SIGINT/SIGTERM
(a managed controller sends its zero command), 2 on a refused configuration.

``--ros-args`` apply to every node of the process (a namespace ``-r __ns:=/robot``, a params
file, a remap); a remap for one node is prefixed with its name (``-r plant:odom:=odom_true``,
rcl's syntax). A ``-p NAME:=VALUE`` would reach every node, and each refuses a parameter it
does not know: ``--param NODE:NAME:=VALUE`` sets one for one node (written to a params file
of its own, read after the others).

A component is one of :data:`COMPONENTS` or ``package.module:Class`` (a class constructed
without arguments, as the package's nodes are). The node modules are loaded by name, as ROS 2
composition loads components: nothing imports them (they stay the leaves of the layers).
"""
from __future__ import annotations

# Before the slow imports: a SIGINT/SIGTERM during start-up ends the process cleanly.
from wmr_sim.ros import signals  # noqa: E402

signals.install()

import argparse  # noqa: E402, I100 - after the signal handlers
import importlib  # noqa: E402
import os  # noqa: E402
from pathlib import Path  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple  # noqa: E402

from wmr_sim.ros.node_runner import EXECUTORS, run_nodes  # noqa: E402
import yaml  # noqa: E402

__all__ = ['COMPONENTS', 'DEFAULT_NODES', 'component', 'main', 'node_params_file',
           'parse_node_params']

# The package's nodes that compose (the recorder drains its bag on its own stop: a process of
# its own; the viewer serves a web socket: one of its own too).
COMPONENTS: Dict[str, str] = {
    'plant': 'wmr_sim.plant_node:PlantNode',
    'plant_mujoco': 'wmr_sim.plant_node:MujocoPlantNode',     # wmr_sim.plants.PLANT_EXECUTABLES
    'trajectory': 'wmr_adp_control.ros.trajectory_node:TrajectoryNode',
    'controller': 'wmr_adp_control.ros.controller_node:ControllerNode',
    'estimator': 'wmr_adp_control.ros.estimator_node:EstimatorNode',
}
DEFAULT_NODES = ('plant', 'trajectory', 'controller')


def component(spec: str) -> Callable[[], Any]:
    """Return the node class of ``spec``: a name of :data:`COMPONENTS` or ``module:Class``."""
    target = COMPONENTS.get(spec, spec)
    module, sep, attr = target.partition(':')
    if not sep or not module or not attr:
        raise ValueError(f"unknown component {spec!r}: one of {', '.join(COMPONENTS)} or "
                         'package.module:Class')
    return getattr(importlib.import_module(module), attr)


def parse_node_params(items: Sequence[str]) -> Dict[str, Dict[str, Any]]:
    """
    Parse ``NODE:NAME:=VALUE`` items into ``{node: {name: value}}`` (VALUE read as YAML).

    Raises ValueError on an item of another form.
    """
    out: Dict[str, Dict[str, Any]] = {}
    for item in items:
        head, sep, value = item.partition(':=')
        node, colon, name = head.partition(':')
        if not sep or not colon or not node or not name:
            raise ValueError(f'--param {item!r}: expected NODE:NAME:=VALUE')
        out.setdefault(node, {})[name] = yaml.safe_load(value)
    return out


def node_params_file(params: Dict[str, Dict[str, Any]], directory: str) -> str:
    """Write ``params`` as a ROS params file (each node in any namespace); return its path."""
    path = os.path.join(directory, 'node_params.yaml')
    with open(path, 'w', encoding='utf-8') as fh:
        yaml.safe_dump({f'/**/{node}': {'ros__parameters': values}
                        for node, values in params.items()}, fh)
    return path


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='composed', description=__doc__.strip().split('\n\n')[0])
    ap.add_argument('--nodes', nargs='+', default=list(DEFAULT_NODES), metavar='NODE',
                    help=f"components, in start-up order (default: {' '.join(DEFAULT_NODES)}); "
                    f"one of {', '.join(COMPONENTS)} or package.module:Class")
    ap.add_argument('--executor', choices=EXECUTORS, default='events',
                    help='events: rclpy.experimental.EventsExecutor (default); single: '
                    'SingleThreadedExecutor')
    ap.add_argument('--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                    help='a parameter of one node (repeatable)')
    return ap


def _split(argv: Sequence[str]) -> Tuple[List[str], List[str]]:
    """Split ``argv`` (no program name) into the tool's arguments and the ROS arguments."""
    argv = list(argv)
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``composed`` with ``argv`` (default: the command line); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    own, ros_args = _split(argv)
    a = _parser().parse_args(own)
    try:
        params = parse_node_params(a.param)
        makers = [component(n) for n in a.nodes]
    except (ValueError, ImportError, AttributeError) as exc:
        print(f'composed: {exc}', file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix='composed_') as tmp:
        if params:
            ros_args = (ros_args or ['--ros-args']) + ['--params-file',
                                                       node_params_file(params, tmp)]
        return run_nodes(makers, 'composed', [str(Path(sys.argv[0]).name)] + ros_args,
                         executor=a.executor)


if __name__ == '__main__':
    raise SystemExit(main())
