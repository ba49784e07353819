#!/usr/bin/env bash
# The architecture evidence at HEAD: the 12-episode runs, and one checkpoint evaluated by the code before and after.
/work/runs/ref/run.sh /work/after_code /work/runs/ref/after_head
ck=/work/runs/fusedfp32_seed1/trial_0/checkpoint.pt
for w in wt_a:before after_code:after; do IFS=: read code name <<< "$w"
  (cd /work/$code && PYTHONPATH=/work/$code OMP_NUM_THREADS=1 /work/main/.venv/bin/hddpg evaluate --checkpoint $ck --episodes 20 --seed 1 --quiet --json > /work/runs/ref/eval_$name.json 2>/work/runs/ref/eval_$name.err)
done
