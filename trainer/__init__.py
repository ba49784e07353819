"""HDDPG, DDPG, D4PG and TD3 learning from the Zenoh-published simulator.

- :mod:`trainer.algos.agent`: the agent contract (a Protocol) and :func:`trainer.algos.agent.make_agent`.
- :mod:`trainer.algos.ddpg`, :mod:`trainer.algos.d4pg`, :mod:`trainer.algos.td3`, :mod:`trainer.algos.hddpg`: one
  algorithm per module; :mod:`trainer.algos.flat_agent` is what the flat ones share.
- Shared machinery: :mod:`trainer.learning.update` (the one off-policy update) and
  :mod:`trainer.learning.fused_update` (it compiled), :mod:`trainer.learning.actor_critic`, :mod:`trainer.learning.networks`,
  :mod:`trainer.learning.buffers`, :mod:`trainer.learning.noise`, :mod:`trainer.learning.acting`, :mod:`trainer.learning.state`
  (saving an agent's state), :mod:`trainer.learning.compute` (device, threads, update path).
- HDDPG's mechanisms: :mod:`trainer.hierarchy.correction` (HIRO's off-policy correction) and
  :mod:`trainer.hierarchy.hindsight` (hindsight relabelling and windows).
- The task and its bridges: :mod:`trainer.runtime.env` (the maze as a Gymnasium environment over
  Zenoh), :mod:`trainer.runtime.gym_envs` (its Gymnasium registration), :mod:`trainer.runtime.bridges` and
  :mod:`trainer.runtime.discovery` (which sim bridges a run uses), :mod:`trainer.runtime.randomization`
  (domain randomisation).
- Running: :mod:`trainer.runtime.collect` (the collection tick training and evaluation share),
  :mod:`trainer.training.runner` (the training loop), :mod:`trainer.runtime.checkpoint`, :mod:`trainer.evaluation.evaluate`,
  :mod:`trainer.evaluation.served_policy` (a bundle evaluated as it ships), :mod:`trainer.runtime.board`
  (TensorBoard) and :mod:`trainer.evaluation.plot`; ``*_cli`` modules are the ``hddpg`` subcommands,
  ``*bench`` modules the ``hddpg bench`` entries.

The trainer never steps the simulator itself: it talks to ``hddpg sim`` over Zenoh (of
:mod:`sim_bridge` it uses only the process launcher, the mazes and their drawings, and the
realism configuration).
"""

__all__: list[str] = []
