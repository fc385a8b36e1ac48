#!/usr/bin/env bash
# Run (or resume) a list of training runs one after another on one core:
#   scripts/run_queue.sh "rher FetchPush 0" "rher FetchPush 1" ...
# Each run lives in results/ALGO/ENV/seedN; an interrupted run resumes from its checkpoint,
# a finished one is skipped (mrher train --resume returns at once when no epochs are left).
set -u
cd "$(dirname "$0")/.."
for job in "$@"; do
  read -r algo env seed extra <<<"$job"
  dir="results/$algo/$env/seed$seed"
  if [ -f "$dir/checkpoint.pt" ]; then
    mrher train --resume "$dir" --no-progress ${extra:-}
  else
    mrher train --algo "$algo" --env "$env" --seed "$seed" --out "$dir" --no-progress ${extra:-}
  fi
done
