"""HDDPG's mechanisms beside its two levels: the off-policy correction, hindsight relabelling,
imagined subgoals and goals, the high level's pretraining on a map, and the subgoal test (line of sight
on a maze's walls or a world's grid)."""

__all__: list[str] = []
