"""
The launch files' own substitution (DESIGN 18): a params file whose node keys match anywhere.

Imports ``launch``, so only the launch files import this module (an apt install of ROS 2);
the pure rewriting it performs is :func:`wmr_adp_control.tools.launch_params.any_namespace_params`,
which the tests run everywhere.
"""
from launch import Substitution
from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions

from wmr_adp_control.tools.launch_params import any_namespace_params

__all__ = ['AnyNamespaceParams']


class AnyNamespaceParams(Substitution):
    """The path of a copy of a params file whose node keys match in any namespace."""

    def __init__(self, path):
        """Take the original file's path (a substitution or text)."""
        super().__init__()
        self._path = normalize_to_list_of_substitutions(path)

    def describe(self):
        """Return a description of this substitution."""
        return f'AnyNamespaceParams({" + ".join(s.describe() for s in self._path)})'

    def perform(self, context):
        """Write the copy and return its path."""
        return any_namespace_params(perform_substitutions(context, self._path))
