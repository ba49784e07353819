# models/hddpg_maze: one policy for any start and any goal of the paper maze, in three stages,
# each after the first starting from the previous stage's chosen checkpoint (run.init_from):
#   far      maze-wide pairs with a growing cell curriculum and far_target.yaml's options, the
#            subgoal test against the walls, Fourier position features; 437 episodes, its last
#            checkpoint handed on
#   map      the high level pretrained on 60 000 transitions imagined over the maze's map, then
#            640 episodes with 8 imagined goals after each segment, the curriculum's bound where
#            the first stage left it (9 moves); its last checkpoint handed on
#   targets  30 % of the episodes and of the imagined goals sent to the named targets S1-S3,
#            20 000 pretraining updates, the bound at the maze's longest pair (22 moves), 300
#            episodes; the checkpoint to ship is its periodic evaluation's best.pt (20 pairs
#            every 50 episodes)
# About 5 h on one core; resumable (hddpg train --resume DIR).
#   hddpg train --recipe maze --out runs/maze
stages:
  - name: far
    checkpoint: last
    extends: &maze [../configs/improved.yaml, ../configs/maze.yaml, ../configs/far_target.yaml]
    run: {seed: 1, episodes: 437, eval_every: 100}
    learn: {update_path: fused}
    hierarchy: &sight {subgoal_test: line_of_sight, position_features: 8, blocked_subgoal_bootstrap: true}
  - name: map
    checkpoint: last
    extends: *maze
    run: {seed: 1, episodes: 640, eval_every: 50}
    anywhere: {max_cells: 9}
    learn: {update_path: fused}
    hierarchy: {<<: *sight, map_pretrain: 60000, imagined_goals: 8}
  - name: targets
    checkpoint: best
    extends: *maze
    run: {seed: 2, episodes: 300, eval_every: 50, checkpoint_every: 10}
    anywhere: {max_cells: 22, targets: 0.3}
    learn: {update_path: fused}
    hierarchy: {<<: *sight, map_pretrain: 20000, imagined_goals: 8}
