#!/usr/bin/env bash
# Screenshot of the rerun viewer on an episode recording (docs/media/id-0000-rerun.png,
# docs/ecosystem.md): record id-0000 with the learned predictor, open the .rrd in the native
# viewer (rerun-sdk 0.47, wavego[viz]) on a virtual X display with Mesa's software Vulkan
# (lavapipe), pause at sim_time ~12 s and grab the screen. Run from the repository root with
# the venv active; needs `apt-get install xvfb xdotool imagemagick mesa-vulkan-drivers`.
# Xvfb runs without Composite: a 32-bit window on it stays black under lavapipe.
# About 40 s (the episode ~14 s, then ~30 s of fixed waits for the software-drawn viewer).
set -euo pipefail
OUT=${1:-docs/media/id-0000-rerun.png}
DISP=${DISP:-:99}
for tool in Xvfb xdotool import rerun wavego; do
  command -v "$tool" > /dev/null || {
    echo "rerun_screenshot: '$tool' not found; apt-get install xvfb xdotool imagemagick" \
      "mesa-vulkan-drivers, and pip install -e '.[viz]' in the active venv" >&2
    exit 1
  }
done
work=$(mktemp -d)
xvfb=
viewer=
cleanup() {
  if [[ -n $viewer ]]; then kill -- "-$viewer" 2> /dev/null || true; fi
  if [[ -n $xvfb ]]; then kill "$xvfb" 2> /dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

wavego run --suite id --episode 0 --predictor learned --selector fixed8 \
  --out "$work/run" --rerun "$work/id-0000.rrd"
# layout: camera rgb | depth | map; K | R_t(j) | r_hat; audit log; side panels collapsed
python - "$work/layout.rbl" << 'EOF'
import sys
import rerun.blueprint as rrb
rrb.Blueprint(
    rrb.Vertical(
        rrb.Horizontal(*(rrb.Spatial2DView(origin=o, name=o)
                         for o in ("camera/rgb", "camera/depth", "map"))),
        rrb.Horizontal(*(rrb.TimeSeriesView(origin=f"risk/{n}", name=n)
                         for n in ("K", "R_t(j)", "r_hat"))),
        rrb.TextLogView(origin="audit", name="audit"),
        row_shares=[5, 3, 2],
    ),
    rrb.BlueprintPanel(state="collapsed"),
    rrb.SelectionPanel(state="collapsed"),
    rrb.TimePanel(state="collapsed", timeline="sim_time"),
).save("wavego", sys.argv[1])
EOF

Xvfb "$DISP" -screen 0 1600x1000x24 -nolisten tcp -extension Composite > "$work/xvfb.log" 2>&1 &
xvfb=$!
export DISPLAY=$DISP
for _ in $(seq 50); do xdotool getdisplaygeometry > /dev/null 2>&1 && break; sleep 0.2; done
xdotool getdisplaygeometry > /dev/null || { cat "$work/xvfb.log" >&2; exit 1; }
WGPU_BACKEND=vulkan setsid rerun --renderer=vulkan "$work/id-0000.rrd" "$work/layout.rbl" \
  > "$work/viewer.log" 2>&1 &
viewer=$!
timeout 60 xdotool search --sync --name '^Rerun$' > /dev/null \
  || { tail -20 "$work/viewer.log" >&2; exit 1; }
sleep 20  # load the recording and lay out the views
xdotool search --name '^Rerun$' windowfocus  # keyboard focus without a click (after a click
# on the top bar the viewer ignored the key and the click that followed)
xdotool key space  # pause playback
sleep 2
# timeline scrubber at sim_time ~12 s; press and release a frame apart (software drawing is slow)
xdotool mousemove 911 985 sleep 0.5 mousedown 1 sleep 0.5 mouseup 1 sleep 1
xdotool mousemove 1590 5  # mouse out of the views (no hover highlight)
sleep 4
mkdir -p "$(dirname "$OUT")"
import -window root "$OUT"
echo "wrote $OUT ($(($(stat -c %s "$OUT") / 1000)) kB)"
