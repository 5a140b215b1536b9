#!/usr/bin/env bash
# Set up everything pickgrid needs on a fresh Debian machine: system packages when missing,
# then .venv/ with the package and its dependencies. Safe to run again; it only does what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3}"
WANT_BROWSER="${WANT_BROWSER:-0}"

need_deb() {  # need_deb PACKAGE: true when the Debian package is not installed
    ! dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"
}

install_debs() {
    local missing=()
    for pkg in "$@"; do need_deb "$pkg" && missing+=("$pkg"); done
    [ ${#missing[@]} -eq 0 ] && return 0
    echo "bootstrap: installing system packages: ${missing[*]}"
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq || true
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

if command -v dpkg-query >/dev/null; then
    install_debs libusb-1.0-0 libgomp1
    [ "$WANT_BROWSER" = "1" ] && install_debs chromium
fi

if [ ! -x .venv/bin/python ]; then
    echo "bootstrap: creating .venv"
    "$PYTHON" -m venv .venv
fi

STAMP=.venv/.pickgrid-installed
if [ ! -f "$STAMP" ] || [ pyproject.toml -nt "$STAMP" ]; then
    echo "bootstrap: installing pickgrid and its dependencies into .venv"
    .venv/bin/python -m pip install -q --upgrade pip
    .venv/bin/python -m pip install -q -e '.[hardware,dev]'
    touch "$STAMP"
fi
