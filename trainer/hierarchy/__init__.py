"""HDDPG's mechanisms beside its two levels: the off-policy correction, hindsight relabelling,
imagined subgoals and goals, the subgoal test (line of sight on a maze's walls or a world's grid),
what a world gives the high level (its measure, sight, free points, map layers), and the scores of
how well a high level points the way."""

__all__: list[str] = []
