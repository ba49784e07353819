"""Training: the loop that collects from the bridges, learns while they step, logs, evaluates
periodically and checkpoints (:mod:`trainer.training.runner`), and the high level's pretraining on
a map that may open it (:mod:`trainer.training.map_pretrain`)."""

__all__: list[str] = []
