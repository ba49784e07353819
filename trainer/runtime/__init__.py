"""What a run talks through, below the agents: the sim bridges (embedded, given or discovered), the
environment over Zenoh and its frames, the environments of a run, the collection tick training and
evaluation share, checkpoints, interruption, domain randomisation and TensorBoard."""

__all__: list[str] = []
