"""
Child processes of the tools and the tests: start, watch, stop in order (DESIGN 9).

Each child runs in its own session (a terminal Ctrl-C reaches the parent only, which stops the
children in order) and gets SIGTERM when the parent dies (util-linux ``setpriv --pdeathsig``
where available; no ``preexec_fn``: the parents have DDS threads running). Signals go to the
child's process group. Its output goes to a log file (stderr to the same file or its own), or
stdout to a pipe.
"""
from __future__ import annotations

import os
import pathlib
import shutil
import signal
import subprocess
import time
from typing import Callable, Dict, List, Optional, Sequence, Union

__all__ = ['Process', 'stop_all', 'STOP_SIGNALS']

PathLike = Union[str, os.PathLike]

# Escalation of stop_all: each signal, then a bounded wait.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)


def _with_parent_death_signal(cmd: List[str]) -> List[str]:
    setpriv = shutil.which('setpriv')
    if setpriv:
        return [setpriv, '--pdeathsig', 'TERM', '--'] + cmd
    return cmd


class Process:
    """
    One child process.

    Parameters
    ----------
    name : str
        For messages.
    cmd : sequence of str
        The command.
    log : path, optional
        File of stdout (and of stderr unless ``err_log``); None: stdout to DEVNULL, or to a
        pipe with ``pipe=True``.
    err_log : path, optional
        File of stderr.
    env : mapping, optional
        The environment (default: the parent's).
    pipe : bool
        stdout to a pipe (text), read with :meth:`communicate`.

    """

    def __init__(self, name: str, cmd: Sequence[str], log: Optional[PathLike] = None,
                 err_log: Optional[PathLike] = None, env: Optional[Dict[str, str]] = None,
                 pipe: bool = False) -> None:
        self.name = name
        self.cmd = list(cmd)
        self.log = pathlib.Path(log) if log is not None else None
        self.err_log = pathlib.Path(err_log) if err_log is not None else None
        self.escalated: Optional[str] = None     # the signal stop_all needed beyond SIGINT
        out = open(self.log, 'wb') if self.log is not None else None
        err = open(self.err_log, 'wb') if self.err_log is not None else None
        try:
            self.popen = subprocess.Popen(
                _with_parent_death_signal(self.cmd), stdin=subprocess.DEVNULL,
                stdout=out if out is not None else (subprocess.PIPE if pipe
                                                    else subprocess.DEVNULL),
                stderr=err if err is not None else (subprocess.STDOUT if out is not None
                                                    else None),
                env=None if env is None else dict(env), start_new_session=True,
                text=pipe)
        finally:
            for fh in (out, err):
                if fh is not None:
                    fh.close()

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> Optional[int]:
        return self.popen.returncode

    def alive(self) -> bool:
        return self.popen.poll() is None

    def send(self, sig: int) -> None:
        """Send ``sig`` to the child's process group (nothing if it has exited)."""
        if not self.alive():
            return
        try:
            os.killpg(self.popen.pid, sig)
        except ProcessLookupError:
            pass

    def wait(self, timeout: float) -> Optional[int]:
        """Wait; return the exit code, or None if still running after ``timeout`` seconds."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> Optional[int]:
        """
        Send ``sig`` and wait; SIGKILL after ``timeout``.

        Returns the exit code after the first signal, None if it took the SIGKILL.
        """
        self.send(sig)
        rc = self.wait(timeout)
        if rc is None:
            self.send(signal.SIGKILL)
            self.popen.wait(timeout=10.0)
        return rc

    def communicate(self, timeout: float) -> str:
        """Read the piped stdout until the child exits (bounded)."""
        out, _ = self.popen.communicate(timeout=timeout)
        return out or ''

    def output(self) -> str:
        """Return the log's text so far (stdout, and stderr if it shares the file)."""
        return _read(self.log)

    def stderr(self) -> str:
        """Return the text of stderr so far (its own file, else the shared log)."""
        return _read(self.err_log) if self.err_log is not None else self.output()

    def tail(self, n: int = 15) -> str:
        """Return the last ``n`` lines of the output, indented."""
        return '\n'.join('    ' + x for x in self.output().splitlines()[-n:])


def _read(path: Optional[pathlib.Path]) -> str:
    if path is None:
        return ''
    try:
        return path.read_text(encoding='utf-8', errors='replace')
    except OSError:
        return ''


def stop_all(processes: Sequence[Process], waits: Sequence[float] = (10.0, 5.0, 5.0),
             hurry: Callable[[], bool] = lambda: False) -> None:
    """
    SIGINT, wait; SIGTERM, wait; SIGKILL, wait: all of ``processes`` in parallel.

    ``waits`` bound each wait [s]; while ``hurry()`` is true the SIGINT and SIGTERM waits are
    cut to 1 s. A process that needed more than SIGINT has the signal's name in ``escalated``.
    """
    for sig, wait in zip(STOP_SIGNALS, waits):
        live = [p for p in processes if p.alive()]
        if not live:
            return
        for p in live:
            if sig != signal.SIGINT:
                p.escalated = signal.Signals(sig).name
            p.send(sig)
        end = time.monotonic() + (min(wait, 1.0) if hurry() and sig != signal.SIGKILL else wait)
        while time.monotonic() < end and any(p.alive() for p in live):
            time.sleep(0.05)
