# models/hddpg_s1: HDDPG on scenario 1 with the paper's budget (400 episodes of at most 500
# steps) and the named improvements of improved.yaml, seed 1, on the fused update path (the plain
# path's mathematics in another order: with today's noise measure seed 1 learns S1 on it, and not
# on the plain path; docs/training_log.md). One stage; the checkpoint to ship is the periodic
# evaluation's best.pt (10 deterministic episodes of the scenario every 50).
#   hddpg train --recipe s1 --out runs/hddpg_s1
stages:
  - name: s1
    checkpoint: best
    extends: [../configs/hddpg_s1.yaml, ../configs/improved.yaml]
    run:
      seed: 1
      eval_every: 50
      eval_episodes: 10
    learn:
      update_path: fused
