#!/usr/bin/env bash
# Open the study report in headless Chromium and take a full-page screenshot.
#   scripts/report-screenshot.sh [STUDY_DIR] [PNG]
# Runs the study first if STUDY_DIR/index.html is missing. Chromium comes from
# scripts/install-chromium.sh (Debian's package when none is on PATH; needs root or sudo).
# Fails if the screenshot is missing or blank.
set -euo pipefail
cd "$(dirname "$0")/.."
study="${1:-study}"
png="${2:-$study/report.png}"

browser="$(scripts/install-chromium.sh)"
if [ ! -f "$study/index.html" ]; then
    cargo run --release -q -p tordyn -- study examples/lab-rig.toml --out "$study"
fi
rm -f "$png"
"$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --window-size=1200,16000 --screenshot="$(realpath -m "$png")" \
    "file://$(realpath "$study/index.html")" 2>/dev/null
size=$(stat -c %s "$png" 2>/dev/null || echo 0)
# A blank 1200x16000 page compresses to a few kB; the report with its figures is far larger.
if [ "$size" -lt 200000 ]; then
    echo "screenshot $png missing or blank ($size bytes)" >&2
    exit 1
fi
echo "screenshot of $study/index.html: $png ($size bytes)"
