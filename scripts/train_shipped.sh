#!/usr/bin/env bash
# Reproduce the shipped policies in vsearch_core/agents/shipped/: train, export, evaluate, record.
#
#   scripts/train_shipped.sh                      # every env × agent, in the order they were trained
#   scripts/train_shipped.sh gaussian_spatial     # one of them
#
# Each policy is trained in parts (`--resume` continues a run to a larger --steps), exactly
# as the shipped ones were on a shared 2-core CPU. Terrain starts from the gaussian
# weights after their first part and camera from the terrain weights (`--init-from`: every tensor of matching
# shape; for camera's 10×20 grid that is the encoder, and for the temporal agent the
# recurrent weights too). The shipped file is the final weights in float16 with no
# optimiser state; its test metrics (100 held-out levels × 3 runs) go to metrics.json.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs}
SHIPPED=vsearch_core/agents/shipped
# short rollouts over many envs, 4 minibatches of 16 whole env sequences, 2 epochs and γ=0.99:
# the most PPO updates per CPU second we found on 2 shared cores
COMMON=(--num-envs 64 --num-steps 16 --num-minibatches 4 --update-epochs 2 --gamma 0.99 --threads 1
        --checkpoint-every 10 --eval-episodes 0 --quiet)

# name env agent "steps of each part, comma-separated" extra-args...
POLICIES=(
  "gaussian_spatial gaussian spatial 163840,327680,430080,634880"
  "gaussian_temporal gaussian temporal 307200,614400,819200,1228800"
  "terrain_spatial terrain spatial 245760 --bf16 true --init-from $RUNS/gaussian_spatial.part1.pt"
  "terrain_temporal terrain temporal 491520 --bf16 true --init-from $RUNS/gaussian_temporal.part1.pt"
  "camera_spatial camera spatial 153600 --bf16 true --init-from $SHIPPED/terrain_spatial.pt --scene-reuse 0.9 --pool-capacity 128"
  "camera_temporal camera temporal 307200 --bf16 true --init-from $SHIPPED/terrain_temporal.pt --scene-reuse 0.9 --pool-capacity 128"
)

ship() {
  local name=$1 env=$2 agent=$3 parts=$4; shift 4
  local run=$RUNS/$name
  if [[ -z ${RECORD_ONLY:-} ]]; then  # RECORD_ONLY=1: only evaluate and record an exported policy
    local part=0
    for steps in ${parts//,/ }; do
      local resume=()
      [[ -f $run/checkpoint.pt ]] && resume=(--resume)
      vsearch train --env "$env" --agent "$agent" --steps "$steps" --out "$run" "${COMMON[@]}" "${resume[@]}" "$@" \
        | tee -a "$run.parts.jsonl"
      part=$((part + 1))
      python -c "from vsearch_core.agents.checkpoint import export_policy; export_policy('$run/agent.pt', '$run.part$part.pt')"
    done
    python -c "from vsearch_core.agents.checkpoint import export_policy; export_policy('$run/agent.pt', '$SHIPPED/$name.pt')"
  fi
  vsearch evaluate --env "$env" --agent "$SHIPPED/$name.pt" --episodes 100 --runs 3 --json --quiet > "$run.eval.json"
  record "$name" "$run"
}

# metrics.json gets this policy's entry; README.md's table is rebuilt from all entries
record() {
  python - "$1" "$2" "$SHIPPED" <<'PY'
import json, sys
from pathlib import Path

name, run, shipped = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
THESIS = {  # Table 4.1: SPL, success, length
    "gaussian_temporal": ("0.24±0.03", "0.99±0.01", "101.25±13.32"), "gaussian_spatial": ("0.29±0.02", "0.99±0.01", "72.16±5.97"),
    "terrain_temporal": ("0.25±0.02", "1.00±0.01", "103.76±11.69"), "terrain_spatial": ("0.27±0.01", "1.00", "79.60±6.88"),
    "camera_temporal": ("0.70±0.02", "1.00", "42.36±2.05"), "camera_spatial": ("0.66±0.03", "1.00", "42.90±1.73"),
}
parts = [json.loads(line) for line in Path(f"{run}.parts.jsonl").read_text().splitlines() if line.strip()]
test = json.loads(Path(f"{run}.eval.json").read_text())
config = json.loads((run / "config.json").read_text())
metrics_path = shipped / "metrics.json"
metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
metrics[name] = {
    "file": f"{name}.pt",
    "env": config["env"], "agent": config["agent"],
    "env_steps": parts[-1]["global_step"],
    "wall_seconds": round(sum(p["train_seconds"] for p in parts), 1),
    "init_from": config.get("init_from"),
    "hyper_parameters": {k: config.get(k) for k in ("num_envs", "num_steps", "num_minibatches", "update_epochs", "gamma",
                                                 "learning_rate", "ent_coef", "bf16", "scene_reuse", "map_channels", "read_position")},
    "test": {k: test[k] for k in ("episodes", "runs", "spl", "success", "length")},
    "thesis": dict(zip(("spl", "success", "length"), THESIS[name])),
}
metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")

def fmt(stat, digits):
    return "n/a" if stat["mean"] is None else f"{stat['mean']:.{digits}f}±{stat['std']:.{digits}f}"

rows = ["| policy | env steps | wall time | SPL | success | length | thesis SPL | thesis success | thesis length |",
        "|---|---|---|---|---|---|---|---|---|"]
for key in THESIS:
    if key in metrics:
        m = metrics[key]
        t = m["test"]
        rows.append(f"| {key} | {m['env_steps']:,} | {m['wall_seconds'] / 60:.0f} min | {fmt(t['spl'], 2)} | {fmt(t['success'], 2)} | "
                    f"{fmt(t['length'], 1)} | {m['thesis']['spl']} | {m['thesis']['success']} | {m['thesis']['length']} |")
readme = shipped / "README.md"
text = readme.read_text() if readme.is_file() else ""
begin, end = "<!-- metrics:begin -->", "<!-- metrics:end -->"
table = begin + "\n" + "\n".join(rows) + "\n" + end
if begin in text:
    text = text[: text.index(begin)] + table + text[text.index(end) + len(end):]
else:
    text += "\n" + table + "\n"
readme.write_text(text)
print(f"recorded {name}: {metrics[name]['test']}")
PY
}

for spec in "${POLICIES[@]}"; do
  read -r -a fields <<< "$spec"
  if [[ $# -eq 0 || " $* " == *" ${fields[0]} "* ]]; then
    ship "${fields[@]}"
  fi
done
