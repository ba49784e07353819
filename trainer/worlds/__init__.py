"""Where the episodes happen: the training's world (or schedule of worlds), the draws of starts
and goals, the curriculum that grows them, and the geodesic distance the rewards may measure."""

__all__: list[str] = []
