# models/hddpg_anymap: the map-aware high level over generated worlds (trainer/configs/anymap.yaml:
# a new world every 10 episodes, map pretraining over the first 30 training worlds, the maze
# bundle's low level frozen), seed 1, 300 episodes. One stage; the checkpoint to ship is the
# periodic evaluation's best.pt (60 pairs over three held-out generated worlds every 50 episodes,
# ranked by success, then fewest collisions, then score). The shipped bundle is best.pt of
# episode 150 (0.92 of the 60 held-out pairs); export it with its warm start for fine-tuning:
#   hddpg train --recipe anymap --out runs/anymap
#   hddpg export --checkpoint runs/anymap/anymap/trial_0/best.pt --out models/hddpg_anymap --warm-start
stages:
  - name: anymap
    checkpoint: best
    extends: [../configs/hddpg_s1.yaml, ../configs/anymap.yaml]
    run:
      seed: 1
      episodes: 300
