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
          python3-matplotlib python3-numba xvfb xauth linuxcnc-uspace)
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
# The linter (make lint, run by make test): ruff from PyPI, pinned, installed into
# its own folder with Debian's pip so FreeCAD's Python packages are never touched.
RUFF_VERSION=0.17.7
RUFF_DIR=${MICROPATTERN_RUFF_DIR:-/var/cache/micropattern/ruff-$RUFF_VERSION}
if [ "$check_only" -eq 0 ] && [ ! -x "$RUFF_DIR/bin/ruff" ]; then
    if ! /usr/bin/python3 -m pip --version >/dev/null 2>&1; then
        if [ "$(id -u)" -ne 0 ]; then
            echo "ensure_deps.sh: the linter needs Debian's pip: apt-get install python3-pip" >&2
            exit 1
        fi
        apt-get update
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends python3-pip
    fi
    echo "ensure_deps.sh: installing ruff $RUFF_VERSION into $RUFF_DIR" >&2
    mkdir -p "$(dirname "$RUFF_DIR")"
    tmp_dir=$(mktemp -d "$(dirname "$RUFF_DIR")/.ruff.XXXXXX")
    /usr/bin/python3 -m pip install --quiet --disable-pip-version-check --no-deps \
        --target "$tmp_dir" "ruff==$RUFF_VERSION"
    rm -rf "$RUFF_DIR"
    mv "$tmp_dir" "$RUFF_DIR"
fi

if ! command -v freecadcmd >/dev/null 2>&1; then
    echo "ensure_deps.sh: freecadcmd is not on PATH although freecad is installed" >&2
    exit 1
fi
