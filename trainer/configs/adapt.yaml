# Fine-tune the map-aware bundle on one map (issue 39, item 3), in at most 30 minutes of wall time:
#   hddpg train --config trainer/configs/adapt.yaml --map my_map.yaml --init-from models/hddpg_anymap \
#       --seed 1 --out runs/my_map
#   hddpg export --checkpoint runs/my_map/trial_0/best.pt --out models/my_map
# The anymap recipe on the one world --map names: no world schedule, the bundle's networks
# (its warm_start.pt: actors, critics and their targets; the low level stays frozen), a short map
# pretraining on this map's imagined transitions so the critic learns its places, pairs over the
# whole map from the first episode, and the periodic evaluation on 20 pairs of the same map
# before the first episode and every 15 after choosing best.pt; the trial ends when its 30 minutes are spent
# (run.wall_budget_min, the pretraining and the evaluations included).
extends: [anymap.yaml]
run:
  episodes: 1000                 # the wall-time budget ends the trial first
  wall_budget_min: 30
  worlds: []
  eval_worlds: []
  eval_every: 15
  eval_first: true               # best.pt is the bundle's own networks unless fine-tuning beats them
  eval_episodes: 20
  init_low_bundle: ''            # the low actor comes with the bundle's warm start
anywhere:
  max_distance: 0.0              # anywhere on the map: the bundle drives every distance already
  grow: 0.0
hierarchy:
  map_pretrain: 1000
  map_pretrain_transitions: 20000
  map_pretrain_worlds: 1          # (read only under run.worlds: without, the world --map names)
