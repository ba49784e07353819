"""The ``hddpg train``, ``evaluate`` and ``plot`` subcommands: each module has ``add_arguments`` and
``run`` and imports the torch-heavy trainer only inside ``run``, so ``hddpg --help`` stays light."""

__all__: list[str] = []
