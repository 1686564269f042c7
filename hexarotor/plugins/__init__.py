"""The plug-in registry (registry.py) and the shipped plug-ins (builtin.py, registered on import). A plug-in of
your own: `from hexarotor.plugins import Plugin, register, Field` (docs/architecture.md)."""

from hexarotor.plugins import builtin  # noqa: F401  (registers the shipped plug-ins)
from hexarotor.plugins.registry import (
    STAGES,
    BuildContext,
    OptionError,
    Plugin,
    options_fields,
    options_for,
    plugin,
    plugins,
    register,
)
from hexarotor.scenario.schema import Field

__all__ = ["STAGES", "BuildContext", "Field", "OptionError", "Plugin", "options_fields", "options_for", "plugin",
           "plugins", "register"]
