#!/usr/bin/env bash
# Make sure a headless Chromium is available for the browser tests (the study report, the
# serve monitoring page), without root and without changing the system: prints the browser's
# path.
#   scripts/install-chromium.sh
#
# In order: $TORDYN_CHROMIUM (an executable), a chromium / chromium-browser / google-chrome on
# PATH, the project's own copy in the cache, and else one fetched into that cache: Debian's
# `chromium` package and those of its dependencies the machine lacks, downloaded with
# `apt-get download` (apt's lists kept in the cache too, no root) and unpacked with `dpkg-deb -x`
# under $TORDYN_CACHE (default ${XDG_CACHE_HOME:-~/.cache}/tordyn)/chromium. About 100 MB and a
# minute or two, once. Exit 3 when none of this is possible (no apt, no registry): the browser
# tests then skip with that message. Safe to run from several test processes at once (a lock).
set -euo pipefail

cache="${TORDYN_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/tordyn}/chromium"
wrapper="$cache/chromium"

find_browser() {
    if [ -n "${TORDYN_CHROMIUM:-}" ] && [ -x "${TORDYN_CHROMIUM}" ]; then
        echo "$TORDYN_CHROMIUM"
        return 0
    fi
    # (TORDYN_CHROMIUM_IGNORE_SYSTEM=1: test the cache path on a machine that has one.)
    # One path at most: the first found.
    if [ -z "${TORDYN_CHROMIUM_IGNORE_SYSTEM:-}" ] &&
        { command -v chromium || command -v chromium-browser || command -v google-chrome; }; then
        return 0
    fi
    if [ -x "$wrapper" ]; then
        echo "$wrapper"
    fi
    return 0
}

browser="$(find_browser)"
if [ -n "$browser" ]; then
    echo "$browser"
    exit 0
fi

cannot() {
    echo "no Chromium for the browser tests: $1. Install Chromium (any package manager) and" \
        "put it on PATH, or set TORDYN_CHROMIUM=/path/to/chromium" >&2
    exit 3
}
command -v apt-get > /dev/null && command -v dpkg-deb > /dev/null ||
    cannot "no apt-get/dpkg-deb here to fetch Debian's package without root"

mkdir -p "$cache"
exec 9> "$cache/.lock"
flock 9
browser="$(find_browser)"
if [ -n "$browser" ]; then
    echo "$browser"
    exit 0
fi

echo "fetching Debian's chromium into $cache (once, without root; about 100 MB) ..." >&2
apt_dir="$cache/apt"
mkdir -p "$apt_dir/lists/partial" "$apt_dir/archives/partial" "$apt_dir/debs"
apt_opts=(
    -o "Dir::State::Lists=$apt_dir/lists"
    -o "Dir::Cache=$apt_dir"
    -o "Dir::Cache::archives=$apt_dir/archives"
    -o "Debug::NoLocking=1"
    -o "APT::Sandbox::User=$(id -un)"
)
apt-get "${apt_opts[@]}" -qq update >&2 || cannot "apt-get update failed (no package registry?)"
# chromium and every package it needs (recursively) that is not installed here.
mapfile -t wanted < <(
    apt-cache "${apt_opts[@]}" depends --recurse --no-recommends --no-suggests --no-conflicts \
        --no-breaks --no-replaces --no-enhances chromium 2> /dev/null |
        grep -E '^[a-z0-9]' | sort -u
)
[ "${#wanted[@]}" -gt 0 ] || cannot "apt knows no package chromium"
# The browser itself always (were it installed, it would be on PATH); its dependencies where
# the machine lacks them.
missing=(chromium chromium-common)
for p in "${wanted[@]}"; do
    case "$p" in chromium | chromium-common) continue ;; esac
    if ! dpkg-query -W -f='${Status}' "$p" 2> /dev/null | grep -q "ok installed"; then
        missing+=("$p")
    fi
done
(cd "$apt_dir/debs" && apt-get "${apt_opts[@]}" -qq download "${missing[@]}" >&2) ||
    cannot "apt-get download failed"
root="$cache/root"
rm -rf "$root.partial"
mkdir -p "$root.partial"
for deb in "$apt_dir"/debs/*.deb; do
    dpkg-deb -x "$deb" "$root.partial"
done
rm -rf "$root"
mv "$root.partial" "$root"
real="$root/usr/lib/chromium/chromium"
[ -x "$real" ] || cannot "the package has no $real"
libs="$root/usr/lib/x86_64-linux-gnu:$root/lib/x86_64-linux-gnu:$root/usr/lib/chromium"
cat > "$wrapper.partial" << EOF
#!/bin/sh
# Written by tordyn's scripts/install-chromium.sh: Debian's chromium unpacked in this cache.
LD_LIBRARY_PATH="$libs\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}" exec "$real" "\$@"
EOF
chmod +x "$wrapper.partial"
mv "$wrapper.partial" "$wrapper"
echo "$wrapper"
