#!/usr/bin/env bash
# Make sure the Debian 12 packages MicroPattern needs are installed.
#
#   tools/ensure_deps.sh [--check]
#
# linuxcnc-uspace is in the default list: the G-code tests run every program
# through LinuxCNC's own interpreter (rs274).  --with-linuxcnc is still accepted.
# Already installed: returns at once without touching apt.
# Missing packages, run as root: apt-get update && apt-get install them.
# Missing packages, not root: prints the apt-get line to run and exits 1.
# --check: never install, only report (exit 1 if something is missing).
set -euo pipefail

packages=(freecad python3-numpy python3-scipy python3-pytest python3-hypothesis
          python3-matplotlib xvfb xauth linuxcnc-uspace)
check_only=0

for arg in "$@"; do
    case "$arg" in
        --with-linuxcnc) ;;     # in the default list now
        --check) check_only=1 ;;
        -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "ensure_deps.sh: unknown option '$arg'" >&2; exit 2 ;;
    esac
done

is_installed() {
    [ "$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null || true)" = "install ok installed" ]
}

missing=()
for pkg in "${packages[@]}"; do
    is_installed "$pkg" || missing+=("$pkg")
done

if [ "${#missing[@]}" -gt 0 ]; then
    apt_line="apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ${missing[*]}"
    if [ "$check_only" -eq 1 ] || [ "$(id -u)" -ne 0 ]; then
        echo "ensure_deps.sh: missing Debian packages: ${missing[*]}" >&2
        echo "Run as root:" >&2
        echo "    $apt_line" >&2
        exit 1
    fi
    echo "ensure_deps.sh: installing ${missing[*]}" >&2
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
    for pkg in "${missing[@]}"; do
        if ! is_installed "$pkg"; then
            echo "ensure_deps.sh: $pkg is still not installed" >&2
            exit 1
        fi
    done
fi

# FreeCAD 0.20.2 runs inside Debian's /usr/bin/python3; the engine needs
# numpy and scipy there (not in whatever python3 comes first on PATH).
if ! /usr/bin/python3 -c "import numpy, scipy" 2>/dev/null; then
    echo "ensure_deps.sh: /usr/bin/python3 cannot import numpy and scipy:" >&2
    /usr/bin/python3 -c "import numpy, scipy" >&2 || true
    exit 1
fi
if ! command -v freecadcmd >/dev/null 2>&1; then
    echo "ensure_deps.sh: freecadcmd is not on PATH although freecad is installed" >&2
    exit 1
fi
