"""The paper's study: its design and identification tables and figures, and the ``dynid paper``
report.  The paper's constants are in :mod:`dynid_env.paper_setup`."""

__all__: list[str] = []
