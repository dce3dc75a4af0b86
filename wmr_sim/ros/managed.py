"""
The managed-node (lifecycle) policy of the plant and the controller (DESIGN 17.2).

:class:`ManagedNode` is an ``rclpy.lifecycle.LifecycleNode`` whose transitions call five hooks
of the subclass and apply one policy:

- construction declares the parameters only (a parameter of the wrong type or an unknown key
  is refused here, as before); the node is ``unconfigured``;
- ``configure`` reads the current parameter values and builds the configuration
  (:meth:`_configure`): a refused configuration logs the reason, naming the parameter, and
  returns FAILURE (the node stays ``unconfigured``: fix the parameter, configure again);
- ``activate`` enables the lifecycle publishers, then :meth:`_activate` starts the work;
- ``deactivate`` calls :meth:`_deactivate` (leave the robot safe) while the publishers are
  still enabled, then disables them;
- ``cleanup`` calls :meth:`_cleanup` (destroy what configure made);
- ``shutdown`` from any primary state does what deactivate and cleanup would;
- any exception in a transition, or :meth:`fail` while active, goes to ``ErrorProcessing``:
  :meth:`_make_safe` (zero torque), cleanup, and back to ``unconfigured``.

With the ``autostart`` parameter (default true, :data:`wmr_sim.paramspec.AUTOSTART`)
:meth:`start_up`, called by :func:`wmr_sim.ros.node_runner.run_node`, configures and
activates at once, so ``ros2 run`` and the demo stay one command; a refused configuration
then ends the process with exit code 2, as it always did.
"""
from __future__ import annotations

from typing import Any, Dict, Optional, Sequence

from lifecycle_msgs.msg import State
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle.node import LifecycleNodeMixin

from wmr_sim.paramspec import ConfigError, ParamSpec
from wmr_sim.ros.params import declare_specs, plain_value

__all__ = ['ManagedNode', 'SUCCESS', 'FAILURE', 'ERROR']

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR

_PRIMARY = {State.PRIMARY_STATE_UNCONFIGURED: 'unconfigured',
            State.PRIMARY_STATE_INACTIVE: 'inactive', State.PRIMARY_STATE_ACTIVE: 'active'}


class ManagedNode(LifecycleNode):
    """
    A lifecycle node with the package's transition policy; see the module docstring.

    Subclasses implement the hooks (each may raise; ``_make_safe`` must not):

    - ``_configure(values)``: build the configuration from ``{name: value}`` (raise
      ConfigError naming the parameter) and create the node's entities;
    - ``_activate()``, ``_deactivate()``, ``_make_safe()``;
    - ``_cleanup()``: destroy what ``_configure`` made, also when it stopped half-way (it is
      called after a refused or failed configure too).
    """

    def __init__(self, name: str, specs: Sequence[ParamSpec], section: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._specs = tuple(specs)
        self._section = section
        self.values: Dict[str, Any] = declare_specs(self, self._specs, section,
                                                    read_only=lambda s: s.name == 'autostart')
        self.active = False
        self.configured = False
        self.config_error: Optional[str] = None
        self.errors = 0                 # transitions through ErrorProcessing
        self._fault: Optional[str] = None

    # -- hooks ----------------------------------------------------------------------------------
    def _configure(self, values: Dict[str, Any]) -> None:
        raise NotImplementedError

    def _activate(self) -> None:
        raise NotImplementedError

    def _deactivate(self) -> None:
        raise NotImplementedError

    def _cleanup(self) -> None:
        raise NotImplementedError

    def _make_safe(self) -> None:
        raise NotImplementedError

    # -- state ----------------------------------------------------------------------------------
    @property
    def lifecycle_state(self) -> str:
        """Return the label of the current state (``unconfigured``, ``active``, ...)."""
        state_id, label = self._state_machine.current_state   # rclpy has no public getter
        return _PRIMARY.get(state_id, label)

    @property
    def faulted(self) -> bool:
        """Tell whether a fault is being processed (``fail()`` on the way to ErrorProcessing)."""
        return self._fault is not None

    @property
    def finalized(self) -> bool:
        """Tell whether the node is shut down (run_node then ends the process)."""
        return self._state_machine.current_state[0] == State.PRIMARY_STATE_FINALIZED

    def current_values(self) -> Dict[str, Any]:
        """Return the current value of every declared spec (set_parameters included)."""
        return {s.name: plain_value(self.get_parameter(s.name).value) for s in self._specs}

    # -- start-up and shutdown (run_node) -------------------------------------------------------
    def start_up(self) -> None:
        """
        Configure and activate when ``autostart`` is true; else wait in ``unconfigured``.

        Raises
        ------
        ConfigError
            The configuration was refused (the process exits with code 2).
        RuntimeError
            A transition went to ErrorProcessing.

        """
        if not self.values['autostart']:
            self.get_logger().info('autostart false: unconfigured, waiting for change_state '
                                   '(configure, then activate)')
            return
        if self.trigger_configure() != SUCCESS:
            if self.config_error is not None:
                raise ConfigError(self.config_error)
            raise RuntimeError('configure failed (see the error above)')
        if self.trigger_activate() != SUCCESS:
            raise RuntimeError('activate failed (see the error above)')

    def close(self) -> None:
        """
        Shut down from any primary state (run_node calls this before destroying the node).

        Should the rclpy context be shut down already (an external shutdown), the state
        machine cannot publish its transition: the shutdown work (deactivate, cleanup) then
        runs without it, and the hooks skip what needs the middleware.
        """
        if self.lifecycle_state not in ('unconfigured', 'inactive', 'active'):
            return
        if self.context.ok():
            self.trigger_shutdown()
        else:
            self.on_shutdown(None)

    def fail(self, reason: str) -> None:
        """Handle a fault while active: through ErrorProcessing (zero torque) to unconfigured."""
        if not self.active:
            self.get_logger().error(f'{reason} (while {self.lifecycle_state})')
            return
        self.get_logger().error(f'{reason}: going to ErrorProcessing (zero torque)')
        self._fault = reason
        self.trigger_deactivate()       # on_deactivate reports ERROR for the fault

    # -- transitions ----------------------------------------------------------------------------
    def _LifecycleNodeMixin__change_state(self, transition_id: int):  # noqa: N802
        """
        Refuse a transition the current state does not have (FAILURE, a warning).

        rclpy's change_state service and ``trigger_*`` would raise inside the executor on
        one (an RCLError: the node would die of ``ros2 lifecycle set`` with a wrong
        transition); this override of the mixin's private dispatcher answers instead.
        """
        allowed = {t[0] for t in self._state_machine.available_transitions}
        if transition_id not in allowed:
            self.get_logger().warn(f'transition {transition_id} is not available in '
                                   f'{self.lifecycle_state}: refused')
            return FAILURE
        return LifecycleNodeMixin._LifecycleNodeMixin__change_state(self, transition_id)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.config_error = None
        try:
            self._configure(self.current_values())
        except ConfigError as exc:
            self.config_error = str(exc)
            self.get_logger().error(f'configure refused: {exc}')
            self._cleanup()             # what was made before the refusal
            return FAILURE
        except Exception as exc:  # noqa: B902 - any failure goes to ErrorProcessing
            self.get_logger().error(f'configure failed: {type(exc).__name__}: {exc}')
            return ERROR
        self.configured = True
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ret = super().on_activate(state)     # enables the lifecycle publishers
        if ret != SUCCESS:
            return ret
        try:
            self._activate()
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'activate failed: {type(exc).__name__}: {exc}')
            return ERROR
        self.active = True
        self.get_logger().info('active')
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        try:
            self._deactivate()
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'deactivate failed: {type(exc).__name__}: {exc}')
            return ERROR
        if self._fault is not None:
            return ERROR
        self.get_logger().info('inactive')
        return super().on_deactivate(state)   # disables the lifecycle publishers

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._cleanup()
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'cleanup failed: {type(exc).__name__}: {exc}')
            return ERROR
        self.configured = False
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            if self.active:
                self.active = False
                self._deactivate()
            if self.configured:
                self._cleanup()
                self.configured = False
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'shutdown: {type(exc).__name__}: {exc}')
            return ERROR
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.errors += 1
        self.active = False
        try:
            self._make_safe()
        except Exception as exc:  # noqa: B902 - safe must not stop the recovery
            self.get_logger().error(f'error processing: zero torque failed: {exc}')
        try:
            self._cleanup()             # also after a configure that failed half-way
        except Exception as exc:  # noqa: B902
            self.get_logger().error(f'error processing: cleanup failed: {exc}')
        self.configured = False
        reason, self._fault = self._fault, None
        self.get_logger().warn('error processed' + (f' ({reason})' if reason else '')
                               + ': unconfigured, zero torque')
        return SUCCESS
