# The flat learner given the map-aware bundle's map inputs (issue 39's comparison): TD3 whose actor
# and critic read the lidar state toward the goal beside the same map-aware state (obs.map_view:
# the 15 x 15 crop of clearance and relative geodesic through the same CNN, the goal's offset and
# the geodesic left), over the same generated worlds, the same held-out evaluation, the same
# curriculum in metres of geodesic and the same collision guard, from scratch (a flat policy has no
# low level to take over):
#   hddpg train --algo td3 --config trainer/configs/anymap_flat.yaml --seed 1 --set run.torch_threads=1 \
#       --out runs/anymap_flat
# It has no bundle (the policy server builds the map-aware state for a hierarchical bundle only);
# hddpg evaluate --checkpoint evaluates it in process. docs/training_log.md has what it measured.
extends: [maze.yaml, world.yaml]
run:
  episodes: 300
  worlds: [maze, rooms, hall]
  world_every: 10
  world_seed: 1000
  eval_worlds: ["random:1:maze", "random:2:rooms", "random:3:hall"]
  eval_every: 50
  eval_episodes: 60
  checkpoint_every: 10
obs:
  map_view: true
learn:
  preact_penalty: 0.01
  buffer_size: 200000            # 473 floats a state: 0.8 GB for states and next states
task:
  guard_stop: 0.3
  guard_slow: 0.6
