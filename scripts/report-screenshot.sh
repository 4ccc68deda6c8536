#!/usr/bin/env bash
# Open the study report in headless Chromium and take a screenshot of the whole page.
#   scripts/report-screenshot.sh [STUDY_DIR] [PNG]
# PNG defaults to STUDY_DIR-report.png beside the study directory (never inside it: the study
# then re-runs into its own directory). Runs the study first if STUDY_DIR/index.html is
# missing. Chromium comes from scripts/install-chromium.sh (one on PATH, else Debian's package
# fetched without root into a cache). The window is as tall as the page: the report records
# its own height (`data-full-height`), read in a first pass. Fails if the screenshot is
# missing or blank.
set -euo pipefail
cd "$(dirname "$0")/.."
study="${1:-study}"
study="${study%/}"
png="${2:-$study-report.png}"
case "$(realpath -m "$png")" in
    "$(realpath -m "$study")"/*)
        echo "refusing to write $png inside the study directory $study (the study could not re-run)" >&2
        exit 2
        ;;
esac

browser="$(scripts/install-chromium.sh)"
if [ ! -f "$study/index.html" ]; then
    cargo run --release -q -p tordyn -- study examples/lab-rig.toml --out "$study"
fi
url="file://$(realpath "$study/index.html")"
flags=(--headless --no-sandbox --disable-gpu --hide-scrollbars)
height=$("$browser" "${flags[@]}" --window-size=1200,1000 --dump-dom "$url" 2> /dev/null |
    grep -o 'data-full-height="[0-9]*"' | grep -o '[0-9]*' || true)
if [ -z "$height" ]; then
    echo "the report did not give its height (an older report? re-run the study)" >&2
    exit 1
fi
rm -f "$png"
"$browser" "${flags[@]}" --window-size=1200,"$height" --screenshot="$(realpath -m "$png")" \
    "$url" 2> /dev/null
size=$(stat -c %s "$png" 2> /dev/null || echo 0)
# A blank page compresses to a few kB; the report with its figures is far larger.
if [ "$size" -lt 200000 ]; then
    echo "screenshot $png missing or blank ($size bytes)" >&2
    exit 1
fi
echo "screenshot of $study/index.html, 1200 x $height px: $png ($size bytes)"
