"""
Start-up and shutdown policy of every node of the package (DESIGN 8.6, 23).

:func:`run_node` is each executable's ``main``: a refused configuration exits with code 2 and a
fatal message naming the parameter; SIGINT / SIGTERM end the node with exit code 0 and no
traceback. :func:`run_nodes` applies the same policy to several nodes composed in one process
on one executor (DESIGN 23); it takes the node constructors, so it knows no node class.
"""
from __future__ import annotations

import sys
import time
from typing import Any, Callable, List, Mapping, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from wmr_sim.paramspec import ConfigError, load_ros_yaml
from wmr_sim.ros import signals

__all__ = ['EXECUTORS', 'EXIT_CONFIG', 'SPIN_TIMEOUT_S', 'explain_init_failure',
           'make_executor', 'run_node', 'run_nodes']

# Exit code of a node that refused its configuration.
EXIT_CONFIG = 2
# Longest executor wait [s]: bounds how long a recorded signal can go unnoticed.
SPIN_TIMEOUT_S = 0.25
# Wall time a finalized managed node still spins, for its last service response [s].
FINAL_SPIN_S = 0.5
# Executors of run_nodes: rclpy's EventsExecutor (rclpy.experimental, C++ event queue; much
# less per-message overhead than the wait-set executor) and the SingleThreadedExecutor.
EXECUTORS = ('events', 'single')
# run_nodes: wall time between two looks at the nodes' lifecycle states [s].
CHECK_S = 0.05


def _params_files(argv: Sequence[str]) -> List[str]:
    files = []
    for i, a in enumerate(argv):
        if a == '--params-file' and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def _mixed_list(sections: Mapping[str, Mapping[str, Any]]) -> Optional[str]:
    for sec, values in sections.items():
        for key, v in values.items():
            if isinstance(v, list) and len({type(e).__name__ for e in v}) > 1:
                return (f'{sec}.{key}: a list must not mix types (write all numbers as floats, '
                        f'e.g. 1.0), got {v!r}')
            if isinstance(v, list) and not v:
                return f'{sec}.{key}: empty lists cannot be typed by the ROS parameter parser'
    return None


def explain_init_failure(exc: Exception, argv: Sequence[str]) -> str:
    """Explain a failed ``rclpy.init`` (usually an unparsable params file)."""
    text = str(exc)
    for path in _params_files(argv):
        try:
            sections = load_ros_yaml(path)
        except ConfigError as cexc:
            return f'{cexc} (rcl: {text})'
        mixed = _mixed_list(sections)
        if mixed:
            return f'{path}: {mixed} (rcl: {text})'
    return text


def run_node(make_node: Callable[[], Any], name: str, args: Optional[List[str]] = None) -> int:
    """
    Init rclpy, build the node, spin until SIGINT/SIGTERM; return the exit code.

    0 on a signal, an external shutdown or a managed node's shutdown transition (no
    traceback), 2 when the configuration is refused (fatal message naming the parameter), 1
    on an unexpected error.
    ``make_node()`` may return a node with a ``start_up()`` method, called before spinning
    (a managed node's autostart), and a ``close()`` method, called before the node is
    destroyed (e.g. to save state).
    """
    early = _init(name, args)
    if early is not None:
        return early
    node = None
    rc = 0
    try:
        # From here on rclpy's handlers see any signal; one that came before is recorded.
        if signals.SIGNALLED:
            return 0
        executor = SingleThreadedExecutor()
        node = make_node()
        start_up = getattr(node, 'start_up', None)
        if start_up is not None:     # a managed node: autostart (DESIGN 17.2)
            start_up()
        executor.add_node(node)
        # Not executor.spin(): rclpy's signal handler does not always wake a wait that has no
        # timer. A bounded wait lets the recorded signal end the loop in any case; with
        # traffic it never times out.
        while rclpy.ok() and not signals.SIGNALLED and not getattr(node, 'finalized', False):
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        if getattr(node, 'finalized', False):
            # Shut down by a change_state request: let its response (and the transition
            # event) leave before the node goes.
            end = time.monotonic() + FINAL_SPIN_S
            while rclpy.ok() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
    except ConfigError as exc:
        rclpy.logging.get_logger(name).fatal(f'invalid configuration: {exc}')
        rc = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    except Exception:
        if rclpy.ok() and not signals.SIGNALLED:
            raise
        # Interrupted by the shutdown (e.g. a publish on a dead context).
        rc = 0
    finally:
        rc = rc or _close([node] if node is not None else [], name)
        rclpy.try_shutdown()
    return rc


def _init(name: str, args: Optional[List[str]]) -> Optional[int]:
    """
    Install the signal policy and init rclpy; return an exit code if the process must end.

    No rclpy signal handlers: a signal is recorded (signals.SIGNALLED) and ends the spin loop,
    so ``close()`` still has the middleware (a managed node's shutdown then sends its zero
    command, DESIGN 17.2). 0 when a signal came first, 2 when rclpy refuses the arguments.
    """
    signals.install()     # normally done already by the node module, before its imports
    argv = list(sys.argv if args is None else args)
    if signals.SIGNALLED:
        return 0
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rclpy raises RCLError (not exported) on a bad params file
        print(f'[FATAL] [{name}]: cannot start: {explain_init_failure(exc, argv)}',
              file=sys.stderr, flush=True)
        return EXIT_CONFIG
    return None


def make_executor(kind: str = 'events'):
    """
    Return a new executor of ``kind`` (:data:`EXECUTORS`).

    ``events`` falls back to the SingleThreadedExecutor where rclpy has no EventsExecutor.
    """
    if kind not in EXECUTORS:
        raise ValueError(f'executor must be one of {EXECUTORS}, got {kind!r}')
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            return SingleThreadedExecutor()
        return EventsExecutor()
    return SingleThreadedExecutor()


def _close(nodes: Sequence[Any], name: str) -> int:
    """Close (managed: shut down) and destroy ``nodes`` in the order given; 1 if a close failed."""
    rc = 0
    for node in nodes:
        close = getattr(node, 'close', None)
        if close is not None:
            try:
                close()
            except Exception as exc:  # shutdown must not hide behind a traceback
                rclpy.logging.get_logger(name).error(
                    f'error while closing {node.get_name()}: {exc}')
                rc = 1
        try:
            node.destroy_node()
        except Exception:
            pass
    return rc


def run_nodes(makers: Sequence[Callable[[], Any]], name: str, args: Optional[List[str]] = None,
              executor: str = 'events') -> int:
    """
    Run the nodes ``makers`` build in one process on one executor; return the exit code.

    The policy of :func:`run_node` for each node (DESIGN 23): all are built first, in order
    (rclpy's global arguments, e.g. ``--params-file``, reach each by its name), then each
    managed node's ``start_up()`` runs (autostart), then one executor spins them all. A node
    finalized by a ``change_state`` request leaves the executor after its last response; the
    process ends on SIGINT/SIGTERM, on an external shutdown, or when every managed node is
    finalized. The nodes are then closed and destroyed in reverse order. Exit codes as
    :func:`run_node`: 0, 2 on a refused configuration (before spinning), 1 on an error.
    """
    early = _init(name, args)
    if early is not None:
        return early
    nodes: List[Any] = []
    rc = 0
    try:
        if signals.SIGNALLED:
            return 0
        spinner = make_executor(executor)
        for make in makers:
            nodes.append(make())
        for node in nodes:
            start_up = getattr(node, 'start_up', None)
            if start_up is not None:
                start_up()
        for node in nodes:
            spinner.add_node(node)
        managed = [n for n in nodes if hasattr(n, 'finalized')]
        ending: dict = {}           # finalized node -> end of its last spin [monotonic s]
        next_check = 0.0
        while not signals.SIGNALLED:
            spinner.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            # Each event is one spin_once: the states are looked at every CHECK_S only.
            now = time.monotonic()
            if now < next_check:
                continue
            next_check = now + CHECK_S
            if not rclpy.ok():
                break
            for node in managed:
                if node not in ending and node.finalized:
                    ending[node] = time.monotonic() + FINAL_SPIN_S
            if ending:
                for node, end in list(ending.items()):
                    if end is not None and time.monotonic() >= end:
                        spinner.remove_node(node)
                        node.destroy_node()
                        nodes.remove(node)
                        ending[node] = None
                if all(end is None for end in ending.values()) and len(ending) == len(managed):
                    break
    except ConfigError as exc:
        rclpy.logging.get_logger(name).fatal(f'invalid configuration: {exc}')
        rc = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    except Exception:
        if rclpy.ok() and not signals.SIGNALLED:
            raise
        rc = 0
    finally:
        rc = rc or _close(list(reversed(nodes)), name)
        rclpy.try_shutdown()
    return rc
