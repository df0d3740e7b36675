#!/usr/bin/env bash
# The thesis's Figures 4.1 and 4.2 at this project's declared budget, trained in pieces like the campaign.
#
#   scripts/sweep.sh scaling                 # Fig. 4.1: gaussian 10/15/20, both agents
#   scripts/sweep.sh generalization          # Fig. 4.2: terrain with 500/1000/5000/10000/unlimited training levels
#   scripts/sweep.sh scaling --parallel 1    # one trial at a time, e.g. beside one campaign seed
#
# The budget: 3M steps per trial and 1 seed per cell (the thesis: 25M steps, 4 runs for Fig. 4.1
# and 3 seeds for Fig. 4.2). Each agent trains from its gaussian row's recipe in every cell of both
# figures (campaign/recipes/gaussian_spatial.toml: 16-step rollouts; gaussian_temporal.toml:
# 128-step rollouts), so that a figure's cells differ only in what the figure varies. Trials live
# in campaign/sweeps/WHAT/TRIAL/ with their config, CSVs and, between pieces, an archived
# checkpoint, which this script restores (checked by SHA-256) before the sweep resumes.
# At the end of a piece: SIGTERM the sweep (`pkill -TERM -f "vsearch experiment"`; this script execs
# it): the running trials checkpoint and return and no queued one starts (tests/test_experiments.py,
# the sigterm test). Then commit their folders once, then `vsearch campaign archive campaign/sweeps/WHAT/*` and
# commit again; `vsearch experiment plot campaign/sweeps/scaling campaign/sweeps/generalization
# --out vsearch_core/experiments/results` (never campaign/sweeps/*: scaling-superseded/ holds the
# records of cells that scaling/ has again, trained before the KL bound, and a cell's trials are averaged)
# redraws the figures that /results shows.
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:?usage: scripts/sweep.sh scaling|generalization [vsearch experiment flags]}
case $what in scaling|generalization) ;; *) echo "scripts/sweep.sh: scaling or generalization, not $what" >&2; exit 2 ;; esac
out=campaign/sweeps/$what
for trial in "$out"/*/; do
  [[ -d $trial ]] || continue
  if [[ ! -f $trial/result.json && ! -f $trial/checkpoint.pt && -f $trial/archive.json ]] && grep -q '"checkpoint.pt"' "$trial/archive.json"; then
    vsearch campaign restore "${trial%/}" --files checkpoint.pt
  fi
done
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
exec vsearch experiment "$what" --seeds 1 --steps 3000000 \
  --recipe spatial=campaign/recipes/gaussian_spatial.toml --recipe temporal=campaign/recipes/gaussian_temporal.toml \
  --out "$out" "${@:2}"
