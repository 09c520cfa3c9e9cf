#!/usr/bin/env bash
# CPU use of `dp tui` attached to a paced run: utime+stime of the TUI process from
# /proc/<pid>/stat over a measurement window, in % of one core.
#
#   tui/scripts/cpu_use.sh [SPEED] [TAB]     e.g.  tui/scripts/cpu_use.sh 10 1
#
# SPEED: the run's speed factor (default 10); TAB: 1 main, 2 gains, 3 latency, 4 tuning
# (default 1). The TUI is given the scenario, so its shadow observer runs (issue 17).
# Environment: BIN (default target/release/dp), WARMUP (s, default 14: the 120 s chart window
# fills at 10x), WINDOW (s, default 20). Run from the workspace root after
# `cargo build --release --bins`; needs tmux.
set -euo pipefail
SPEED=${1:-10}
TAB=${2:-1}
BIN=${BIN:-target/release/dp}
WARMUP=${WARMUP:-14}
WINDOW=${WINDOW:-20}
NAME=cpu$$
OUT=$(mktemp -d)
"$BIN" run config/scenarios/sea_state_2.toml --mode paced --speed "$SPEED" --name "$NAME" \
  --out "$OUT/run" --no-plots >"$OUT/run.log" 2>&1 &
RUN=$!
cleanup() {
  tmux -L "$NAME" send-keys -t tui q 2>/dev/null || true
  sleep 1
  kill "$RUN" 2>/dev/null || true
  wait "$RUN" 2>/dev/null || true
  tmux -L "$NAME" kill-server 2>/dev/null || true
  rm -rf "$OUT"
}
trap cleanup EXIT
sleep 1
tmux -L "$NAME" new-session -d -s tui -x 160 -y 48 \
  "$BIN tui config/scenarios/sea_state_2.toml --attach $NAME --gains config/gains/default.toml; sleep 5"
sleep 1
PID=$(pgrep -f "^$BIN tui config/scenarios/sea_state_2.toml --attach $NAME" | head -1)
tmux -L "$NAME" send-keys -t tui "$TAB"
sleep "$WARMUP"
TCK=$(getconf CLK_TCK)
cpu() { awk '{print $14 + $15}' "/proc/$PID/stat"; }
C0=$(cpu)
T0=$(date +%s.%N)
sleep "$WINDOW"
C1=$(cpu)
T1=$(date +%s.%N)
TICK=$(tmux -L "$NAME" capture-pane -p -t tui | head -1 | grep -o 'tick [0-9]*' || echo "no telemetry")
awk -v c0="$C0" -v c1="$C1" -v t0="$T0" -v t1="$T1" -v tck="$TCK" -v s="$SPEED" -v tab="$TAB" -v tick="$TICK" \
  'BEGIN { c = (c1 - c0) / tck; w = t1 - t0;
           printf "speed %sx tab %s: %.2f s CPU in %.1f s = %.1f %% of one core (run at %s)\n", s, tab, c, w, 100 * c / w, tick }'
