# A second stage for the map-aware bundle (issue 39): the anymap recipe's chosen networks trained on
# over new generated worlds, rooms and mazes in turn (seeds from 2000: neither stage 1's training
# worlds nor the held-out ones), a new world every 5 episodes, pairs anywhere on each map, no map
# pretraining (stage 1 did it), the low level frozen as before. The periodic evaluation drives the
# same 60 held-out pairs before the first episode and every 30 after, so best.pt is never worse than
# the starting networks by that measure; the trial ends when its 60 minutes are spent.
#   hddpg train --config trainer/configs/anymap_polish.yaml --init-from models/hddpg_anymap \
#       --seed 1 --out runs/anymap_polish
extends: [anymap.yaml]
run:
  episodes: 2000                 # the wall-time budget ends the trial first
  wall_budget_min: 60
  worlds: [rooms, maze]
  world_every: 5
  world_seed: 2000
  eval_every: 30
  eval_first: true
  init_low_bundle: ''            # the low actor comes with the starting checkpoint
anywhere:
  max_distance: 0.0              # anywhere on the map: stage 1 ended with every distance
  grow: 0.0
hierarchy:
  map_pretrain: 0
