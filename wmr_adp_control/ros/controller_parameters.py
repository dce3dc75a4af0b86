"""
The controller node's run-time parameter changes (DESIGN 8.6, 17.2): accepted or refused.

While unconfigured any value its spec admits is taken (configure checks the whole set).
Configured, ``FIXED_AT_START`` keys (the method, the rate, the mode, the weights file, the
wheels) are refused, and a gain change is validated as a whole with ``controller_config``
and applied with ``set_params`` (the learned weights kept), or refused with the reason.
"""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult

from wmr_adp_control.config import controller_config, CONTROLLER_SPECS
from wmr_sim.paramspec import ConfigError, validate
from wmr_sim.ros.params import values_with

__all__ = ['FIXED_AT_START', 'apply_parameters']

# Parameters that cannot change while the node is configured.
FIXED_AT_START = ('method', 'rate_hz', 'lockstep', 'weights_file', 'wheels.right_joint',
                  'wheels.left_joint', 'wheels.right_sign', 'wheels.left_sign',
                  'wheels.command_joints')


def apply_parameters(node, parameters) -> SetParametersResult:
    """Accept (and apply to the controller ``node``) or refuse ``parameters``."""
    new = values_with(node.values, parameters, CONTROLLER_SPECS)
    if new is None:          # not ours (use_sim_time, qos overrides)
        return SetParametersResult(successful=True)
    if not node.configured:
        try:
            validate(new, CONTROLLER_SPECS, 'controller')
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        node.values = new
        return SetParametersResult(successful=True)
    for name in FIXED_AT_START:
        if new[name] != node.values[name]:
            return SetParametersResult(
                successful=False,
                reason=f'controller.{name} cannot change while configured (cleanup, set it, '
                       'configure again)')
    try:
        cfg = controller_config(new)
        node.ctrl.set_params(cfg.params)
    except (ConfigError, ValueError) as exc:
        return SetParametersResult(successful=False, reason=str(exc))
    old = node.cfg
    node.cfg, node.values = cfg, new
    node.lockstep.set_timeout(cfg.state_timeout_s)
    node.realtime.set_timeout(cfg.state_timeout_s)
    if cfg.weights_save_period_s != old.weights_save_period_s:
        node.weights.set_period(cfg.weights_save_period_s)
    node.get_logger().info('parameters updated: ' + ', '.join(
        f'{p.name}={p.value}' for p in parameters))
    return SetParametersResult(successful=True)
