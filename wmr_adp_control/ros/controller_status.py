"""
The controller node's ``/diagnostics`` status (DESIGN 8.6, 17.3): level, message and values.

Reads the node's counters and its controller's status; publishes nothing itself.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Tuple

from wmr_sim.ros.diagnostics import ERROR, OK, WARN

__all__ = ['controller_status']


def controller_status(node) -> Tuple[int, str, Dict[str, Any]]:
    """
    Return ``(level, message, values)`` of the controller ``node`` in its current state.

    Unconfigured: WARN with the reason a configure was refused, if it was. Otherwise the
    counters, the controller's status, and the loop rate and jitter of the steps since the
    last report (:class:`wmr_sim.loop_stats.LoopStats`).
    """
    state = node.lifecycle_state
    if node.ctrl is None:
        refused = f' (configure refused: {node.config_error})' if node.config_error else ''
        return WARN, f'{state}: no command{refused}', {
            'lifecycle': state, 'steps': node.steps, 'error_transitions': node.errors,
            'configure_error': node.config_error or ''}
    cfg, st, critic = node.cfg, node.ctrl.status, node.ctrl.critic
    wnorm = math.sqrt(sum(w * w for w in critic.W)) if critic else 0.0
    level, message = OK, 'tracking'
    if not node.active:
        level, message = WARN, f'{state}: no command'
    elif st.nonfinite:
        level, message = ERROR, 'non-finite values in the controller'
    elif node.stale:
        level, message = WARN, f'zero torque: {node.stale_reason}'
    elif node.steps == 0:
        level, message = WARN, 'waiting for state and reference'
    elif st.traction_limited:
        level, message = WARN, 'wheel spin: torque limited (DESIGN 13)'
    elif st.mode == 'recover':
        level, message = WARN, 'far from the path: recovery law (DESIGN 14)'
    values = {
        'lifecycle': state, 'error_transitions': node.errors,
        'mode': 'lockstep' if cfg.lockstep else 'real time',
        'method': cfg.params.method, 'steps': node.steps,
        'rejected_odom': node.rejected['odom'],
        'rejected_joint_states': node.rejected['joint_states'],
        'rejected_reference': node.rejected['reference'],
        'rejected_nonfinite_input': st.rejected, 'nonfinite_internal': st.nonfinite,
        'saturated_steps': node.saturated, 'e1_clamped_steps': node.e1_clamped,
        'stale_events': node.stale_events, 'zero_torque_steps': node.stale_steps,
        'rejected_clock': node.clock_guard.rejected, 'restarts': node.restarts,
        'rate_limited_states': node.rate_limited_states,
        'unpaired_steps': node.unpaired_steps,
        'waiting_for': 'n/a' if cfg.lockstep else ', '.join(
            node.realtime.missing(node.get_clock().now().nanoseconds)),
        'critic_unsafe_events': st.unsafe_events,
        'weight_norm': f'{wnorm:.6g}',
        'hjb_residual': f'{critic.last_residual:.6g}' if critic else 'n/a',
        'tau': f'{st.tau[0]:.4g}, {st.tau[1]:.4g}',
        'd_hat': f'{st.d_hat[0]:.4g}, {st.d_hat[1]:.4g}',
        'supervisor_mode': st.mode or 'none',
        'handovers': st.handovers, 'fallbacks': st.fallbacks,
        'traction_limited': st.traction_limited,
    }
    values.update(node.loop_stats.report())
    return level, message, values
