"""
Helpers of the node integration tests: installed executables as processes, and a probe node.

Executables are the installed ones (``<prefix>/lib/wmr_adp_control/<exe>``, the prefix found
through the ament index as ``ros2 run`` does). Every process is ended in teardown (SIGINT,
then SIGKILL), every wait is bounded.
"""
from __future__ import annotations

import os
import pathlib
import random
import signal
import time
from typing import Callable, Dict, List, Optional

from wmr_adp_control.tools.processes import Process

PACKAGE = 'wmr_adp_control'

# Other test runs on the machine take ROS domains 1..100 (conftest, Makefile: from a PID).
# Each graph test takes its own domain from the rest of Fast DDS's valid range, so a
# concurrent run elsewhere cannot cross-talk with it (a second /clock breaks lockstep).
PRIVATE_DOMAINS = (101, 232)


def private_domain() -> int:
    """Return a ROS domain id for one test graph, unlikely to be used by anything else."""
    rng = random.Random(os.getpid() * 1_000_003 + time.monotonic_ns())
    return rng.randint(*PRIVATE_DOMAINS)


class Proc(Process):
    """
    One node process (tools.processes.Process) in ``domain``.

    Its stdout and stderr go to files of their own, unbuffered and uncoloured.
    """

    def __init__(self, exe: pathlib.Path, args: List[str], logdir: pathlib.Path, name: str,
                 domain: Optional[int] = None):
        env = dict(os.environ)
        if domain is not None:
            env['ROS_DOMAIN_ID'] = str(domain)
        env.setdefault('PYTHONUNBUFFERED', '1')
        env['RCUTILS_COLORIZED_OUTPUT'] = '0'
        env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
        self.out_path = logdir / f'{name}.out'
        self.err_path = logdir / f'{name}.err'
        super().__init__(name, [str(exe)] + list(args), log=self.out_path,
                         err_log=self.err_path, env=env)

    def output(self) -> str:
        """Return stdout and stderr."""
        return super().output() + self.stderr()


class Launcher:
    """Starts installed executables; ``close()`` ends whatever is still running."""

    def __init__(self, prefix: pathlib.Path, logdir: pathlib.Path, domain: Optional[int] = None):
        self.lib = prefix / 'lib' / PACKAGE
        self.logdir = logdir
        self.domain = domain
        self.procs: List[Proc] = []
        self._count: Dict[str, int] = {}

    def start(self, exe: str, *args: str) -> Proc:
        n = self._count.get(exe, 0)
        self._count[exe] = n + 1
        proc = Proc(self.lib / exe, list(args), self.logdir, f"{exe}{n or ''}", self.domain)
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for p in self.procs:
            p.send(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for p in self.procs:
            if p.wait(max(0.1, deadline - time.monotonic())) is None:
                p.send(signal.SIGKILL)
                p.popen.wait(timeout=10.0)


class Probe:
    """A test-side rclpy node with its own context and executor."""

    def __init__(self, name: str = 'wmr_test_probe', domain: Optional[int] = None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def subscribe(self, msg_type, topic: str, convert: Callable = lambda m: m, depth: int = 10000,
                  reliable: bool = True, transient_local: bool = False):
        """
        ``(list, subscription)``: every message (converted) with its arrival time.

        ``transient_local``: also the publisher's history from before the match (the
        evaluation streams keep 1000 samples for late joiners).
        """
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                         else DurabilityPolicy.VOLATILE)
        got: list = []
        sub = self.node.create_subscription(
            msg_type, topic, lambda m: got.append((time.monotonic(), convert(m))), qos)
        return got, sub

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def call(self, srv_type, name: str, request, timeout: float = 10.0,
             resend_s: Optional[float] = None):
        """
        Call a service (bounded); returns the response or raises AssertionError.

        ``resend_s``: for a query that may be repeated (GetState), send it again when no
        answer came within that many seconds. A server that sees the request before its reply
        writer has matched the new client drops the reply (rmw_fastrtps: "failed to send
        response (timeout)"); service_is_ready() does not tell that apart.
        """
        client = self.node.create_client(srv_type, name)
        try:
            assert self.spin_until(client.service_is_ready, timeout), f'service {name} not ready'
            deadline = time.monotonic() + timeout
            futures = [client.call_async(request)]
            while not any(f.done() for f in futures) and time.monotonic() < deadline:
                wait = deadline - time.monotonic() if resend_s is None else min(
                    resend_s, deadline - time.monotonic())
                if not self.spin_until(lambda: any(f.done() for f in futures), wait) \
                        and resend_s is not None and time.monotonic() < deadline:
                    futures.append(client.call_async(request))
            done = [f for f in futures if f.done()]
            assert done, f'service {name} did not answer'
            return done[0].result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node_name: str, values: dict):
        """Call SetParameters on ``node_name``; return the list of SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return self.call(SetParameters, f'{node_name}/set_parameters', req).results

    def get_parameters(self, node_name: str, names: List[str]) -> list:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        req = GetParameters.Request()
        req.names = list(names)
        res = self.call(GetParameters, f'{node_name}/get_parameters', req)
        return [parameter_value_to_python(v) for v in res.values]

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)


# --- small helpers of the graph tests ------------------------------------------------------------

def params(cfg) -> List[str]:
    """``--ros-args --params-file cfg``."""
    return ['--ros-args', '--params-file', str(cfg)]


def data(msg) -> list:
    """Return the values of a Float64MultiArray."""
    return list(msg.data)


def diagnostics(msg) -> List[dict]:
    """Return ``[{key: value, plus 'name' and 'level'}]`` of a DiagnosticArray."""
    out = []
    for s in msg.status:
        d = {kv.key: kv.value for kv in s.values}
        d['name'], d['level'] = s.name, s.level
        out.append(d)
    return out


def no_traceback(*procs: Proc) -> None:
    """Assert that no process printed a Python traceback."""
    for p in procs:
        err = p.stderr()
        assert 'Traceback' not in err, f'{p.name} stderr:\n{err[-3000:]}'
