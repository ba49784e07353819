"""The files of a trial's folder, named once: what the training loop, the periodic evaluation,
the recipes, the exporter and the plots read and write (no torch here, so that the command line
can name them)."""

CHECKPOINT = "checkpoint.pt"
"""The trial's last checkpoint, written atomically."""
EPISODES = "episodes.jsonl"
"""One JSON line per training episode."""
WARM_START = "warm_start.pt"
"""A bundle's networks for a fine-tuning run (``hddpg export --warm-start``)."""
BEST, BEST_JSON, EVALUATIONS = "best.pt", "best.json", "evaluations.jsonl"
"""The best periodic evaluation's checkpoint and figures, and every evaluation's line."""
