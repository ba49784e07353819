"""Evaluating policies: the episode loop and its metrics, checkpoint and bundle evaluation, the
periodic evaluation that keeps the best checkpoint, a goal-after-goal tour and the learning curves."""

__all__: list[str] = []
