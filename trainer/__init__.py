"""HDDPG, DDPG, D4PG and TD3 learning from the Zenoh-published simulator.

- :mod:`trainer.agent`: the agent contract (a Protocol) and :func:`trainer.agent.make_agent`.
- :mod:`trainer.ddpg`, :mod:`trainer.d4pg`, :mod:`trainer.td3`, :mod:`trainer.hddpg`: one
  algorithm per module; :mod:`trainer.flat_agent` is what the flat ones share.
- Shared machinery: :mod:`trainer.update` (the one off-policy update) and
  :mod:`trainer.fused_update` (it compiled), :mod:`trainer.actor_critic`, :mod:`trainer.networks`,
  :mod:`trainer.buffers`, :mod:`trainer.noise`, :mod:`trainer.acting`, :mod:`trainer.state`
  (saving an agent's state), :mod:`trainer.compute` (device, threads, update path).
- HDDPG's mechanisms: :mod:`trainer.correction` (HIRO's off-policy correction) and
  :mod:`trainer.hindsight` (hindsight relabelling and windows).
- The task and its bridges: :mod:`trainer.env` (the maze as a Gymnasium environment over
  Zenoh), :mod:`trainer.gym_envs` (its Gymnasium registration), :mod:`trainer.bridges` and
  :mod:`trainer.discovery` (which sim bridges a run uses), :mod:`trainer.randomization`
  (domain randomisation).
- Running: :mod:`trainer.collect` (the collection tick training and evaluation share),
  :mod:`trainer.runner` (the training loop), :mod:`trainer.checkpoint`, :mod:`trainer.evaluate`,
  :mod:`trainer.served_policy` (a bundle evaluated as it ships), :mod:`trainer.board`
  (TensorBoard) and :mod:`trainer.plot`; ``*_cli`` modules are the ``hddpg`` subcommands,
  ``*bench`` modules the ``hddpg bench`` entries.

The trainer never steps the simulator itself: it talks to ``hddpg sim`` over Zenoh (of
:mod:`sim_bridge` it uses only the process launcher, the mazes and their drawings, and the
realism configuration).
"""

__all__: list[str] = []
