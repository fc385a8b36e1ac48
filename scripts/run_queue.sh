#!/usr/bin/env bash
# Run (or resume) a list of training runs one after another on one core:
#   scripts/run_queue.sh "rher FetchPush 0" "rher FetchPush 1" ...
#   scripts/run_queue.sh "rher-eps0.05=rher FetchPush 1 --random-eps 0.05"  # LABEL=ALGO
# Each run lives in results/LABEL/ENV/seedN (LABEL is ALGO unless given, as the sweeps name
# their runs); an interrupted run resumes from its checkpoint, a finished one is skipped
# (mrher train --resume returns at once when no epochs are left).
# WAIT_PID=N waits for process N to end first, to queue behind a run already on this core.
# STOP_BY=09:05 (or an ISO date and time) ends the queue cleanly by then: a run stops after
# the last epoch that fits (mrher train --stop-by) and no later run starts.
set -u
cd "$(dirname "$0")/.."
if [ -n "${WAIT_PID:-}" ]; then
  while kill -0 "$WAIT_PID" 2>/dev/null; do sleep 20; done
fi
stop=()
if [ -n "${STOP_BY:-}" ]; then
  # one time for the whole queue: "2h" or "09:05" read once, now, not at each run's start
  when=$(python -c 'import sys, datetime as d; from mrher.cli import parse_stop_by
try: print(d.datetime.fromtimestamp(parse_stop_by(sys.argv[1])).isoformat())
except Exception as e: sys.exit(f"run_queue.sh: STOP_BY: {e}")' "$STOP_BY") || exit 2
  stop=(--stop-by "$when")
fi
for job in "$@"; do
  read -r name env seed extra <<<"$job"
  label="${name%%=*}"
  algo="${name#*=}"
  dir="results/$label/$env/seed$seed"
  if [ -f "$dir/checkpoint.pt" ]; then
    mrher train --resume "$dir" --no-progress "${stop[@]}"
  else
    mrher train --algo "$algo" --env "$env" --seed "$seed" --out "$dir" --no-progress \
      "${stop[@]}" ${extra:-}
  fi
  [ $? -eq 4 ] && exit 4  # stopped by STOP_BY: the rest waits for the next queue
done
