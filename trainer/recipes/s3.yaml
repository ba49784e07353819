# models/hddpg_s3: as s2.yaml, toward scenario 3's target, seed 0. One stage of 350 episodes;
# the checkpoint to ship is the periodic evaluation's best.pt (10 episodes of the scenario from
# the maze's start every 50). The shipped bundle is that run's best.pt at 350.
#   hddpg train --recipe s3 --out runs/s3
stages:
  - name: s3
    checkpoint: best
    extends: [../configs/hddpg_s3.yaml, ../configs/improved.yaml, ../configs/to_target.yaml,
              ../configs/far_target.yaml]
    run:
      seed: 0
      episodes: 350
    learn:
      update_path: fused
