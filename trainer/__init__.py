"""HDDPG, DDPG, D4PG and TD3 learning from the Zenoh-published simulator, laid out by what each
part does (each subpackage imports only those after it, and :mod:`trainer.config`):

- :mod:`trainer.cli`: the ``hddpg train``, ``evaluate`` and ``plot`` subcommands;
- :mod:`trainer.training`: the training loop, the high level's map pretraining, warm starts;
- :mod:`trainer.evaluation`: the episode loop and metrics, checkpoint and bundle evaluation,
  periodic evaluation, tours, learning curves;
- :mod:`trainer.algos`: the agent contract and the algorithms (DDPG, TD3, D4PG, HDDPG);
- :mod:`trainer.hierarchy`: HDDPG's mechanisms (correction, hindsight, imagined subgoals, the
  subgoal test, what a world gives the high level);
- :mod:`trainer.runtime`: the sim bridges, the environment over Zenoh, the collection tick,
  checkpoints, interruption, domain randomisation, TensorBoard;
- :mod:`trainer.worlds`: the training's worlds, start/goal draws, curriculum, geodesic;
- :mod:`trainer.learning`: the one off-policy update, networks, buffers, noise, agent state.

Beside them, light modules every part may read: :mod:`trainer.config` (the training config),
:mod:`trainer.config_upgrade` (configs and checkpoints of earlier versions), :mod:`trainer.recipe`
(``hddpg train --recipe``) and :mod:`trainer.run_files` (the names of a trial's files).

The trainer never steps the simulator itself: it talks to ``hddpg sim`` over Zenoh (of
:mod:`sim_bridge` it uses only the process launcher, the mazes and their drawings, and the
realism configuration).
"""

__all__: list[str] = []
