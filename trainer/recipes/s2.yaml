# models/hddpg_s2: HDDPG toward scenario 2's far target by a reverse curriculum
# (to_target.yaml) with far_target.yaml's options (the twin low critic, OU noise on the low
# level, the collision guard, imagined subgoals), seed 1, the fused update path. One stage of
# 300 episodes; the checkpoint to ship is the periodic evaluation's best.pt (10 episodes of the
# scenario from the maze's start every 50). The shipped bundle is that run's best.pt at 300.
#   hddpg train --recipe s2 --out runs/s2
stages:
  - name: s2
    checkpoint: best
    extends: [../configs/hddpg_s2.yaml, ../configs/improved.yaml, ../configs/to_target.yaml,
              ../configs/far_target.yaml]
    run:
      seed: 1
      episodes: 300
    learn:
      update_path: fused
