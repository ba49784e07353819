"""What every algorithm learns with: the one off-policy update (:mod:`trainer.learning.update`,
its compiled twin :mod:`trainer.learning.fused_update` and the terms both share,
:mod:`trainer.learning.td_terms`), actor-critic pairs, networks, replay buffers, exploration noise,
acting, the compute settings and the saving of an agent's state."""

__all__: list[str] = []
