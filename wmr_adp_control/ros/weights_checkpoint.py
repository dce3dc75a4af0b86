"""
The controller node's critic-weights file: loaded at configure, saved while running (DESIGN 8.6).

No rclpy: the node passes its logger's messages through the return values and exceptions.
"""
from __future__ import annotations

import datetime
import os
import time
from typing import Any, Dict, Optional

from wmr_adp_control.weights_io import load_weights, save_weights, WeightsFileError
from wmr_sim.paramspec import ConfigError

__all__ = ['WeightsCheckpoint', 'SAVE_ERRORS']

# What a save can raise: logged, never a crash.
SAVE_ERRORS = (OSError, WeightsFileError)


class WeightsCheckpoint:
    """
    ``controller.weights_file``: where the critic's weights persist ('' = nowhere).

    Parameters
    ----------
    path : str
        The file ('' = none); its directory must exist.
    period_s : float
        Wall time between periodic saves [s].

    """

    def __init__(self, path: str, period_s: float) -> None:
        self.path = path
        self.loaded_from: Optional[str] = None
        self._steps_at_save = 0
        self.set_period(period_s)

    def set_period(self, period_s: float) -> None:
        """Change the save period [s] (the next save is one period from now)."""
        self.period_s = period_s
        self._next = time.monotonic() + period_s

    def load_into(self, ctrl, method: str) -> None:
        """
        Load the file (if it exists) as ``ctrl``'s initial weights.

        Raises
        ------
        ConfigError
            The directory is missing, the file is unreadable, or the method has no critic.

        """
        path = self.path
        if not path:
            return
        directory = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(directory):
            raise ConfigError(f'controller.weights_file: directory {directory} does not exist')
        if not os.path.exists(path):
            return
        try:
            weights, _ = load_weights(path)
        except WeightsFileError as exc:
            raise ConfigError(f'controller.weights_file: {exc}') from exc
        if ctrl.critic is None:
            raise ConfigError(f'controller.weights_file: method {method} has no critic to load '
                              'weights into')
        ctrl.restart(weights)     # as if configured with these initial weights
        self.loaded_from = path

    def save(self, ctrl, meta: Dict[str, Any]) -> bool:
        """Write the weights now (if a file is set and there is a critic); True when written."""
        critic = ctrl.critic
        if not self.path or critic is None:
            return False
        save_weights(self.path, critic.W, dict(
            meta, critic_updates=critic.updates, loaded_from=self.loaded_from,
            saved_at=datetime.datetime.now(datetime.timezone.utc).isoformat()))
        self._steps_at_save = meta.get('controller_steps', 0)
        return True

    def due(self, steps: int) -> bool:
        """Tell whether a periodic save is due: a period passed and the controller stepped."""
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period_s
        return bool(self.path) and steps != self._steps_at_save

    def worth_saving(self, steps: int) -> bool:
        """Tell whether a final save has something to keep (steps taken or weights loaded)."""
        return bool(self.path) and (steps > 0 or self.loaded_from is not None)
