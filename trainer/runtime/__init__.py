"""Running a training: the sim bridges (embedded, given or discovered), the environment over Zenoh,
the collection tick, the training loop, checkpoints, interruption, domain randomisation and
TensorBoard."""

__all__: list[str] = []
