#!/usr/bin/env bash
# Make sure a headless Chromium is available for the browser tests (the study report, the
# serve monitoring page). Installs Debian's `chromium` package when none is on PATH; needs root
# or sudo. Safe to run from several test processes at once: the install is serialized by a
# lock, and a second caller finds the browser installed. Prints the browser's path.
#   scripts/install-chromium.sh
set -euo pipefail

find_browser() {
    if [ -n "${TORDYN_CHROMIUM:-}" ] && [ -x "${TORDYN_CHROMIUM}" ]; then
        echo "$TORDYN_CHROMIUM"
        return 0
    fi
    command -v chromium || command -v chromium-browser || command -v google-chrome || true
}

browser="$(find_browser)"
if [ -z "$browser" ]; then
    exec 9>"${TMPDIR:-/tmp}/tordyn-install-chromium.lock"
    flock 9
    browser="$(find_browser)"
    if [ -z "$browser" ]; then
        echo "installing Debian package chromium (for the browser tests) ..." >&2
        sudo=""
        [ "$(id -u)" = 0 ] || sudo="sudo"
        # apt's own lock may be held briefly by another package manager run: wait for it.
        $sudo apt-get -o DPkg::Lock::Timeout=300 update -qq >&2
        DEBIAN_FRONTEND=noninteractive $sudo apt-get -o DPkg::Lock::Timeout=300 \
            install -y -qq --no-install-recommends chromium >&2
        browser="$(find_browser)"
    fi
fi
if [ -z "$browser" ]; then
    echo "no Chromium after installing Debian's chromium package" >&2
    exit 1
fi
echo "$browser"
