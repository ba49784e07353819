"""HDDPG, DDPG and D4PG learning from the Zenoh-published simulator.

- :mod:`trainer.networks`, :mod:`trainer.buffers`, :mod:`trainer.noise`: shared machinery.
- :mod:`trainer.ddpg`, :mod:`trainer.d4pg`, :mod:`trainer.hddpg`: one algorithm per module.
- :mod:`trainer.correction`: HIRO's off-policy correction of high-level transitions.
- :mod:`trainer.env` (Gymnasium environment over Zenoh), :mod:`trainer.hierarchy` (the
  hierarchical task on top), :mod:`trainer.runner` (the training loop), :mod:`trainer.evaluate`.

The trainer never imports the simulator: it talks to ``hddpg sim`` over Zenoh.
"""

__all__: list[str] = []
