#!/usr/bin/env bash
# The training campaign behind the shipped policies, one piece per call.
#
#   scripts/campaign.sh gaussian_spatial_s1      # start the run, or resume it exactly where it stopped
#
# Each run lives in campaign/NAME/ (config.json, progress.csv, validation.csv, checkpoint.pt,
# best.pt). Commit those at the end of a piece; the next piece, on any machine, resumes from
# them. SIGTERM/SIGINT checkpoint before exiting. One process per core, one torch thread each.
# A record kept without its checkpoint.pt is refused (vsearch train never starts over a run).
set -euo pipefail
cd "$(dirname "$0")/.."
name=${1:?usage: scripts/campaign.sh ENV_AGENT_sSEED}
IFS=_ read -r env agent seed <<<"$name"
seed=${seed#s}
run=campaign/$name
recipe=campaign/recipes/${env}_${agent}.toml
if [[ -f $recipe && ( $seed -ge 21 || ! -d $run ) ]]; then
  # a Table 4.1 row's fixed recipe (its seeds are s21, s22, s23): every PPO setting and the
  # reason for each departure from Table 3.1 are in the file; a resumed run keeps its config.json
  args=(--env "$env" --agent "$agent" --seed "$seed" --out "$run" --recipe "$recipe")
else
  # the runs before the recipes (s1-s16): the thesis's architectures (C = 32 as in the
  # reference code), PPO as Table 3.1 except short rollouts for more updates per CPU second,
  # and a constant learning rate as in the reference run. A resumed run keeps the config.json
  # it started with, whatever this script says now. The learning rate is 2.5e-4, half the
  # reference's: these rollouts make 5.3x more Adam steps per sample than its 8 minibatches
  # of 2048, and gaussian_temporal_s1 (5e-4) collapsed at 1.9M steps after approx-KL spikes
  # of 0.06-0.075 (every episode to the 1000-step limit).
  args=(--env "$env" --agent "$agent" --seed "$seed" --out "$run" --steps 25000000 --learning-rate 2.5e-4
        --num-envs 64 --num-steps 16 --num-minibatches 4 --update-epochs 2 --gamma 0.99
        --bf16 true --threads 1 --checkpoint-every 100000 --checkpoint-minutes 5
        --validation-episodes 100)
  [[ $agent == spatial ]] && args+=(--read-position false)
  [[ $env == camera ]] && args+=(--scene-reuse 0.9 --pool-capacity 128)
  [[ -f $run/checkpoint.pt ]] || args+=(--validate-every 100000)
fi
# a run paused between pieces is archived (its state is in the history, not in every clone): bring it back
if [[ ! -f $run/checkpoint.pt && -f $run/archive.json ]] && grep -q '"checkpoint.pt"' "$run/archive.json"; then
  vsearch campaign restore "$run" --files checkpoint.pt
fi
# a resumed run keeps the validation cadence in its config.json (a later flag still overrides it)
[[ -f $run/checkpoint.pt ]] && args+=(--resume)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
exec vsearch train "${args[@]}" "${@:2}"
