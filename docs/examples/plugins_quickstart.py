"""Plugin host quick start: look plugins up, register one at run time, read errors.

Run: ``python docs/examples/plugins_quickstart.py`` (tested by
tests/plugins/test_docs_examples.py).
"""

from dynid_env.plugins import PluginHost, UnknownPluginError, hookimpl


class TraceCriterion:
    """A toy criterion: only here to show registration (see the author guide)."""

    name = "trace_demo"


class NotebookPlugin:
    @hookimpl
    def dynid_add_criteria(self):
        return [TraceCriterion]


def main() -> PluginHost:
    # A fresh host; nothing is imported until a registry is first used.
    host = PluginHost()
    host.register(NotebookPlugin(), name="notebook")

    criteria = host.criteria                 # entry points load here
    print("criteria:", ", ".join(criteria.names()))
    info = criteria.info("trace_demo")
    print("trace_demo from", info.plugin, "defined in", info.module)

    try:
        criteria.get("trace_dmeo")
    except UnknownPluginError as err:        # typo -> closest names + the list
        print("error:", err)

    for failure in host.failures:            # broken plugins never hide the others
        print("failed:", failure.describe())
    return host


if __name__ == "__main__":
    main()
