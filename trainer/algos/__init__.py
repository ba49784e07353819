"""The algorithms, one module each: the agent contract and its factory (:mod:`trainer.algos.agent`),
what the flat agents share (:mod:`trainer.algos.flat_agent`), DDPG, TD3, D4PG, and HDDPG (the paper's
Algorithm 1, its extensions given to it as parts from :mod:`trainer.hierarchy`)."""

__all__: list[str] = []
