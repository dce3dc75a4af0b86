"""
The import rules of the two packages (DESIGN 1), checked from the code's own imports.

Every module of ``wmr_sim`` and ``wmr_adp_control`` belongs to one layer (the longest matching
prefix of :data:`LAYERS`); a module may import the modules of the layers its own layer lists,
and only there. The pure layers import no ROS runtime. Imports inside function bodies of the
packages' own modules are refused (they hide a dependency, often to dodge a cycle), and the
module graph must have no cycle. Function-body imports count for the graph too.
"""
from __future__ import annotations

import ast
import pathlib
from typing import Dict, Iterable, List, Set, Tuple

PACKAGES = ('wmr_sim', 'wmr_adp_control')

# layer: (module prefixes, layers it may import)
LAYERS: Dict[str, Tuple[Tuple[str, ...], Tuple[str, ...]]] = {
    'sim.core': (('wmr_sim',), ('sim.core',)),
    'sim.ros': (('wmr_sim.ros',), ('sim.core', 'sim.ros')),
    'sim.node': (('wmr_sim.plant_node',), ('sim.core', 'sim.ros')),
    'ctl.core': (('wmr_adp_control',), ('sim.core', 'ctl.core')),
    'ctl.io': (('wmr_adp_control.bag',), ('sim.core', 'ctl.core', 'ctl.io')),
    # The live view's conversions (DESIGN 19): pure, but they import foxglove-sdk.
    'ctl.live': (('wmr_adp_control.live',), ('sim.core', 'ctl.core', 'ctl.live')),
    'ctl.ros': (('wmr_adp_control.ros',), ('sim.core', 'sim.ros', 'ctl.core', 'ctl.io',
                                           'ctl.ros')),
    'ctl.node': (('wmr_adp_control.ros.controller_node', 'wmr_adp_control.ros.trajectory_node',
                  'wmr_adp_control.ros.recorder_node', 'wmr_adp_control.ros.estimator_node',
                  'wmr_adp_control.ros.viewer_node'),
                 ('sim.core', 'sim.ros', 'ctl.core', 'ctl.io', 'ctl.live', 'ctl.ros')),
    'tools': (('wmr_adp_control.tools',), ('sim.core', 'sim.ros', 'ctl.core', 'ctl.io',
                                           'ctl.live', 'ctl.ros', 'tools')),
}

# Layers that must not import the ROS runtime (rclpy, messages, middleware).
PURE_LAYERS = ('sim.core', 'ctl.core', 'ctl.io', 'ctl.live')
ROS_RUNTIME = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'rosgraph_msgs',
               'rosidl_runtime_py', 'rmw', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'sensor_msgs',
               'trajectory_msgs', 'diagnostic_msgs', 'lifecycle_msgs')

MAX_LINES = 450


def modules(root: pathlib.Path, packages: Iterable[str] = PACKAGES) -> Dict[str, pathlib.Path]:
    """``{dotted module name: file}`` of every module of ``packages`` under ``root``."""
    out = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob('*.py')):
            parts = f.relative_to(root).with_suffix('').parts
            name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
            out[name] = f
    return out


def layer_of(module: str) -> str:
    """Return the layer of ``module``: the one with the longest matching prefix."""
    best, size = '', -1
    for layer, (prefixes, _) in LAYERS.items():
        for p in prefixes:
            if (module == p or module.startswith(p + '.')) and len(p) > size:
                best, size = layer, len(p)
    if not best:
        raise KeyError(f'{module} is in no layer')
    return best


def _imports(tree: ast.AST, module: str, is_package: bool) -> List[Tuple[str, bool, int]]:
    """Return ``(imported name, inside a function, line)`` for every import in ``tree``."""
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            fn = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend((a.name, in_function, child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = module.split('.')
                    base = base[:len(base) - child.level + (1 if is_package else 0)]
                    mod = '.'.join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ''
                # ``from pkg import name``: the submodule pkg.name if there is one, else pkg
                # (import_graph resolves each to the longest existing module).
                found.extend((f'{mod}.{a.name}', in_function, child.lineno) for a in child.names)
            visit(child, fn)

    visit(tree, False)
    return found


def import_graph(root: pathlib.Path, packages: Iterable[str] = PACKAGES):
    """
    ``(edges, external, local_in_function)``.

    ``edges[m]``: the package modules ``m`` imports; ``external[m]``: the top-level names of
    other distributions it imports; ``local_in_function``: ``(m, imported, line)`` of package
    imports inside a function body.
    """
    mods = modules(root, packages)
    edges: Dict[str, Set[str]] = {m: set() for m in mods}
    external: Dict[str, Set[str]] = {m: set() for m in mods}
    in_function: List[Tuple[str, str, int]] = []
    for m, path in mods.items():
        tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
        for name, in_fn, line in _imports(tree, m, path.name == '__init__.py'):
            top = name.split('.')[0]
            if top not in packages:
                if top and top != '__future__':
                    external[m].add(top)
                continue
            target = name
            while target and target not in mods:
                target = target.rpartition('.')[0]
            # Importing a submodule also runs its packages' __init__: not an edge of its own.
            if not target or target == m or m.startswith(target + '.'):
                continue
            edges[m].add(target)
            if in_fn:
                in_function.append((m, target, line))
    return edges, external, in_function


def cycles(edges: Dict[str, Set[str]]) -> List[List[str]]:
    """Return the strongly connected components of more than one module (Tarjan), each sorted."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on: Set[str] = set()
    out: List[List[str]] = []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in edges.get(v, ()):
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def violations(root: pathlib.Path, packages: Iterable[str] = PACKAGES) -> List[str]:
    """Every broken rule, one line each (empty when the tree keeps them all)."""
    packages = tuple(packages)
    edges, external, in_function = import_graph(root, packages)
    out = []
    for m, targets in sorted(edges.items()):
        mine = layer_of(m)
        allowed = LAYERS[mine][1]
        for t in sorted(targets):
            theirs = layer_of(t)
            if theirs not in allowed:
                out.append(f'{m} ({mine}) imports {t} ({theirs})')
        if mine in PURE_LAYERS:
            for ext in sorted(external[m] & set(ROS_RUNTIME)):
                out.append(f'{m} ({mine}, pure) imports the ROS runtime: {ext}')
    for m, target, line in sorted(set(in_function)):
        out.append(f'{m}:{line} imports {target} inside a function')
    for comp in cycles(edges):
        out.append('import cycle: ' + ' <-> '.join(comp))
    return out


def long_modules(root: pathlib.Path, packages: Iterable[str] = PACKAGES,
                 limit: int = MAX_LINES) -> List[str]:
    """Return ``module (n lines)`` for every module longer than ``limit`` lines."""
    return [f'{m} ({n} lines)' for m, path in modules(root, packages).items()
            if (n := len(path.read_text(encoding='utf-8').splitlines())) > limit]
