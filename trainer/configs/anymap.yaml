# One map-aware bundle for worlds it has never seen (issue 39), in one command:
#   hddpg train --config trainer/configs/anymap.yaml --seed 1 --set run.torch_threads=1 --out runs/anymap_s1
# The maze-wide recipe on any world (improved, maze, far_target, world: the curriculum in metres of
# geodesic, the collision guard, imagined subgoals and goals, map pretraining), over generated
# worlds: a new one every 10 episodes (random:1000+k, maze, rooms and hall in turn), the sim
# switching at the reset that names it. The high level reads the map (hierarchy.map_view: a 15 x 15
# crop at 0.2 m of clearance and relative geodesic, through a small CNN) and proposes an offset
# from the robot, so nothing it learns is tied to one world's coordinates. The low level is the
# shipped maze bundle's, kept as it is (learn.freeze_low). Before the first episode the high level
# learns on transitions imagined over the first 30 training worlds' maps. The periodic evaluation
# drives 60 pairs over three held-out worlds (seeds the schedule never trains on) and keeps
# best.pt. docs/training.md ("A map-aware high level over generated worlds") has what it measured.
extends: [improved.yaml, maze.yaml, far_target.yaml, world.yaml]
run:
  worlds: [maze, rooms, hall]
  world_every: 10
  world_seed: 1000
  eval_worlds: ["random:1:maze", "random:2:rooms", "random:3:hall"]
  eval_every: 50
  eval_episodes: 60              # 20 pairs per held-out world (at most 1000 steps each)
  checkpoint_every: 10
  init_low_bundle: models/hddpg_maze
anywhere:
  max_distance: 4.0              # the low level drives already and the high level is pretrained
  window: 30
learn:
  freeze_low: true
  update_path: plain
noise:
  param_sigma: 0.05              # the high actor's (the low one is frozen); at 0.2 a pretrained actor's
                                 # perturbed copies pointed the way in 20-35 % of held-out pairs (docs/training.md)
hierarchy:
  map_view: true
  subgoal_test: line_of_sight
  subgoal_clearance: 0.30        # 0.25 m from the surface: a 0.8 m door leaves a 0.3 m band (0.1 m at 0.40)
  blocked_subgoal_bootstrap: true
  imagined_goals: 8
  imagined_goal_pool: 32
  map_pretrain: 4000
  map_pretrain_transitions: 60000
  map_pretrain_worlds: 30
