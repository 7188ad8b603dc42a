"""The project's own tests use the therblig pytest plugin, loaded exactly once.

When therblig is installed with its ``pytest11`` entry point, pytest has loaded the plugin as
``therblig`` already; when the tests run from a checkout, or with ``-p therblig.testing.plugin``,
it may not have.  Declaring ``pytest_plugins`` here would register the module a second time
in the first case (pytest refuses that), so the plugin is registered here only if absent.
"""

import therblig.testing.plugin as therblig_plugin


def pytest_configure(config):
    manager = config.pluginmanager
    if not manager.has_plugin("therblig") and not manager.is_registered(therblig_plugin):
        manager.register(therblig_plugin, "therblig")
