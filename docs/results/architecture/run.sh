#!/usr/bin/env bash
# Reference episodes of each algorithm before the issue-12 refactor (code at $1, output to $2).
code=$1; out=$2; mkdir -p $out
for algo in hddpg ddpg d4pg; do
  cfg=""; [ $algo = hddpg ] && cfg="--config trainer/configs/improved.yaml"
  (cd $code && PYTHONPATH=$code OMP_NUM_THREADS=1 /work/main/.venv/bin/hddpg train --algo $algo --scenario 1 $cfg --seed 1 \
     --episodes 12 --max-steps 200 --out $out/$algo --set run.torch_threads=1 --set learn.update_path=plain --quiet --json > $out/$algo.json 2>$out/$algo.err)
done
