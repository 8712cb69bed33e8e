#!/usr/bin/env bash
# A Debian 13 (trixie) root beside the host, to run MicroPattern on FreeCAD 1.0.
#
#   tools/debian13_root.sh [--root DIR] ensure
#   tools/debian13_root.sh [--root DIR] run [--bind HOSTDIR:TARGET ...] [--env NAME=VALUE ...]
#                                           [--private-tmp] -- CMD [ARG ...]
#   tools/debian13_root.sh [--root DIR] versions
#
# DIR defaults to $MICROPATTERN_TRIXIE_ROOT or /var/cache/micropattern/trixie
# (outside any checkout, so one machine builds it once).  Needs root.
#
# ensure    debootstraps a minbase trixie root (installing debootstrap on the host
#           first if missing), then installs the packages listed below inside it.
#           A stamp file in the root lists what was asked for: when the list is
#           unchanged it returns at once, without apt; when it changed, only the
#           missing packages are installed (packages dropped from the list stay).
#           The mirror is the host's: taken from its apt sources at run time.
# run       runs CMD inside the root (chroot) in a private mount and PID namespace:
#           /proc, /sys, /dev (with /dev/pts, /dev/shm) and /tmp (the host's, or a
#           private tmpfs with --private-tmp) are mounted there, and this checkout
#           is bound at its own absolute path.  Nothing is ever mounted on the
#           host: the mounts vanish with the namespace, whatever ends the command
#           (failure, Ctrl-C, kill), and so do processes CMD left behind.  Ctrl-C
#           reaches CMD as usual; TERM or HUP sent to this script (timeout, CI) is
#           passed on to CMD.  Standard input and the terminal are CMD's.
#           Environment: HOME=/root LANG=C.UTF-8 a standard PATH, TERM, plus --env.
#           The working directory is the caller's when it exists inside the root.
#           Exit status: CMD's.
# versions  prints FreeCAD's, Python's, numpy's and OpenCASCADE's versions there.
#
# Two 'ensure' at once on one machine: the second waits for the first (DIR.lock).
set -euo pipefail

# ---- what the root holds ------------------------------------------------------
SUITE=trixie
# Required packages; a trailing '?' means "only if trixie has it".
PACKAGES=(freecad python3-numpy python3-scipy python3-pytest python3-hypothesis
          python3-matplotlib python3-numba xvfb xauth linuxcnc-uspace?)
# Installed by debootstrap itself (needed before the first apt-get update).
BOOTSTRAP_INCLUDE=debian-archive-keyring

SCRIPT_DIR=$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)
REPO=$(cd "$SCRIPT_DIR/.." && pwd)
ROOT=${MICROPATTERN_TRIXIE_ROOT:-/var/cache/micropattern/trixie}
STAMP_NAME=.micropattern-packages          # in the root: the package list installed
BOOTSTRAP_MARK=.micropattern-bootstrapped  # in the root: debootstrap finished
STD_PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin

die() { echo "debian13_root.sh: $*" >&2; exit 1; }
say() { echo "debian13_root.sh: $*" >&2; }
usage() { sed -n '2,31p' "$(readlink -f "${BASH_SOURCE[0]}")" | sed 's/^# \{0,1\}//'; }

need_root() { [ "$EUID" -eq 0 ] || die "must run as root (debootstrap, chroot and mounts need it)"; }

# ---- the host's mirror ----------------------------------------------------------
# Prints "MAIN_URI SECURITY_URI" from the host's apt sources (deb822 *.sources and
# one-line *.list); SECURITY_URI is "-" when the host lists none.
host_mirrors() {
    local files=() f
    for f in /etc/apt/sources.list.d/*.sources; do [ -f "$f" ] && files+=("$f"); done
    local lists=()
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do [ -f "$f" ] && lists+=("$f"); done
    {
        # deb822: one stanza per paragraph; print "URI SUITE" for each deb URI and suite
        if [ "${#files[@]}" -gt 0 ]; then
            awk '
                function flush() {
                    if (types ~ /(^| )deb( |$)/ && enabled != "no")
                        for (i = 1; i <= nu; i++) for (j = 1; j <= ns; j++) print u[i], s[j]
                    types = ""; enabled = ""; nu = 0; ns = 0
                }
                /^[ \t]*#/ { next }
                /^[ \t]*$/ { flush(); next }
                {
                    key = tolower($1); sub(/:$/, "", key)
                    if (key == "types") { types = $0; sub(/^[^:]*:[ \t]*/, "", types) }
                    else if (key == "enabled") enabled = tolower($2)
                    else if (key == "uris") { nu = 0; for (k = 2; k <= NF; k++) u[++nu] = $k }
                    else if (key == "suites") { ns = 0; for (k = 2; k <= NF; k++) s[++ns] = $k }
                }
                END { flush() }' "${files[@]}"
        fi
        if [ "${#lists[@]}" -gt 0 ]; then
            # one-line: deb [opts] URI SUITE COMPONENTS...
            awk '$1 == "deb" { i = 2; if ($2 ~ /^\[/) { while (i <= NF && $i !~ /\]$/) i++; i++ }
                               print $i, $(i + 1) }' "${lists[@]}"
        fi
    } | awk '
        $2 ~ /-security$/ { if (sec == "") sec = $1; next }
        $2 ~ /-(updates|backports|proposed-updates)$/ { next }
        $1 ~ /^(https?|file):/ && $1 !~ /security/ { if (main == "") main = $1 }
        END { if (main != "") { print main, (sec == "" ? "-" : sec) } }'
}

# ---- mounts, in a namespace of their own -----------------------------------------
# in_root [--private-tmp] [--bind H:T ...] [--env N=V ...] -- CMD...: runs CMD chrooted in
# $ROOT inside a new mount + PID namespace (unshare), so no mount reaches the host and no
# process outlives CMD.  The inner shell does the mounting; its argv carries everything.
in_root() {
    local private_tmp=0 binds=() envs=()
    while [ "$#" -gt 0 ]; do
        case "$1" in
            --private-tmp) private_tmp=1; shift ;;
            --bind) [ "$#" -ge 2 ] || die "--bind needs HOSTDIR:TARGET"; binds+=("$2"); shift 2 ;;
            --env) [ "$#" -ge 2 ] || die "--env needs NAME=VALUE"; envs+=("$2"); shift 2 ;;
            --) shift; break ;;
            *) die "in_root: unexpected '$1'" ;;
        esac
    done
    [ "$#" -gt 0 ] || die "no command given (run ... -- CMD)"
    local b
    for b in "${binds[@]+"${binds[@]}"}"; do
        case "$b" in
            *:/*) [ -e "${b%%:*}" ] || die "--bind: host path '${b%%:*}' does not exist" ;;
            *) die "--bind wants HOSTDIR:/ABSOLUTE/TARGET, got '$b'" ;;
        esac
    done
    local e
    for e in "${envs[@]+"${envs[@]}"}"; do
        case "$e" in [A-Za-z_]*=*) ;; *) die "--env wants NAME=VALUE, got '$e'" ;; esac
    done
    # Inner script, PID 1 of the new namespace (argv: root repo private_tmp nbinds binds...
    # CMD...): makes the mounts, runs CMD (the chroot) and waits for it.  PID 1 of a PID
    # namespace only gets the signals it handles, so it forwards TERM and HUP to CMD; it
    # leaves INT alone (Ctrl-C reaches CMD straight from the terminal, same process group).
    # CMD is started with INT and QUIT at their defaults (a background job of a shell
    # without job control would ignore them) and with the caller's standard input (fd 3).
    # shellcheck disable=SC2016
    local inner='
        set -eu
        root=$1 repo=$2 ptmp=$3 n=$4; shift 4
        mount --make-rprivate /
        mount -t proc -o nosuid,nodev,noexec proc "$root/proc"
        mount --rbind /sys "$root/sys"
        mount --rbind /dev "$root/dev"
        if [ "$ptmp" = 1 ]; then mount -t tmpfs -o mode=1777,nosuid,nodev tmpfs "$root/tmp"
        else mount --rbind /tmp "$root/tmp"; fi
        mkdir -p "$root$repo"
        mount --bind "$repo" "$root$repo"
        while [ "$n" -gt 0 ]; do
            src=${1%%:*} dst=${1#*:}
            if [ -d "$src" ]; then mkdir -p "$root$dst"
            else mkdir -p "$(dirname "$root$dst")"; [ -e "$root$dst" ] || : >"$root$dst"; fi
            mount --rbind "$src" "$root$dst"
            shift; n=$((n - 1))
        done
        set +e
        env --default-signal=INT,QUIT "$@" <&3 3<&- &
        child=$!
        trap "kill -TERM $child 2>/dev/null" TERM
        trap "kill -HUP $child 2>/dev/null" HUP
        trap "" INT
        while :; do
            wait "$child"; rc=$?
            kill -0 "$child" 2>/dev/null || break
        done
        exit "$rc"
    '
    # chroot; a clean environment; then the caller's working directory if it exists there.
    # shellcheck disable=SC2016   # $0 and $@ belong to the inner sh
    local cmd=(chroot "$ROOT" /usr/bin/env -i HOME=/root LANG=C.UTF-8 "PATH=$STD_PATH"
               "TERM=${TERM:-dumb}" "${envs[@]+"${envs[@]}"}"
               /bin/sh -c 'cd "$0" 2>/dev/null || cd /; exec "$@"' "$PWD" "$@")
    # unshare --fork blocks INT and TERM in its own (parent) process, so this script stays
    # the parent: TERM or HUP sent to it (timeout, CI, kill) goes on to PID 1 of the
    # namespace, which passes it to CMD.  --kill-child: when unshare dies, the namespace's
    # PID 1 gets SIGKILL and with it every process in there; the mounts were only ever
    # in the namespace, so nothing is left mounted on the host, whatever ends the run.
    exec 3<&0
    unshare --mount --propagation private --pid --fork --kill-child -- \
        /bin/sh -c "$inner" sh "$ROOT" "$REPO" "$private_tmp" \
        "${#binds[@]}" "${binds[@]+"${binds[@]}"}" "${cmd[@]}" <&3 &
    local pid=$! rc=0
    exec 3<&-
    trap 'forward_signal TERM '"$pid" TERM
    trap 'forward_signal HUP '"$pid" HUP
    trap ':' INT                            # CMD has it from the terminal; keep waiting
    while :; do
        rc=0
        wait "$pid" || rc=$?
        kill -0 "$pid" 2>/dev/null || break
    done
    trap - TERM HUP INT
    return "$rc"
}

# forward_signal SIG UNSHARE_PID: send SIG to PID 1 of the namespace (unshare's child).
forward_signal() {
    local kids=() init
    read -r -a kids <"/proc/$2/task/$2/children" 2>/dev/null || true
    for init in "${kids[@]+"${kids[@]}"}"; do
        kill -s "$1" "$init" 2>/dev/null || true
    done
}

# ---- ensure ---------------------------------------------------------------------
# The stamp: comment lines, then one package spec of PACKAGES per line.
# Shell builtins only: the fast path of 'ensure' starts no program.
wanted_spec() { printf '%s\n' "${PACKAGES[@]}"; }
stamp_spec() {
    [ -f "$ROOT/$STAMP_NAME" ] || return 1
    local line
    while IFS= read -r line; do [[ $line == \#* ]] || printf '%s\n' "$line"; done <"$ROOT/$STAMP_NAME"
}

bootstrap_root() {
    if [ -d "$ROOT" ] && [ ! -f "$ROOT/$BOOTSTRAP_MARK" ]; then
        # An interrupted debootstrap: start again.  Never remove through a mount.
        local mounted
        mounted=$(findmnt -rn -o TARGET | awk -v r="$ROOT" 'index($0, r "/") == 1 || $0 == r')
        if [ -n "$mounted" ]; then
            die "$ROOT is incomplete and something is mounted under it; unmount it first"
        fi
        say "removing the incomplete root $ROOT"
        rm -rf --one-file-system "$ROOT"
    fi
    [ -f "$ROOT/$BOOTSTRAP_MARK" ] && return 0
    if ! command -v debootstrap >/dev/null 2>&1; then
        say "installing debootstrap on the host"
        apt-get update -q
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends debootstrap
    fi
    local mirrors main sec
    mirrors=$(host_mirrors)
    [ -n "$mirrors" ] || die "found no Debian mirror in the host's apt sources (/etc/apt/sources.list*)"
    read -r main sec <<<"$mirrors"
    say "debootstrap $SUITE (minbase) into $ROOT from the host's mirror"
    mkdir -p "$(dirname "$ROOT")"
    local keyring=()
    [ -f /usr/share/keyrings/debian-archive-keyring.gpg ] &&
        keyring=(--keyring=/usr/share/keyrings/debian-archive-keyring.gpg)
    debootstrap --variant=minbase --include="$BOOTSTRAP_INCLUDE" "${keyring[@]}" \
        "$SUITE" "$ROOT" "$main"
    # apt sources of the root: the same mirror, trixie + updates (+ security if the host has one)
    mkdir -p "$ROOT/etc/apt/sources.list.d" "$ROOT/etc/apt/apt.conf.d"
    rm -f "$ROOT/etc/apt/sources.list"
    {
        printf 'Types: deb\nURIs: %s\nSuites: %s %s-updates\nComponents: main\n' "$main" "$SUITE" "$SUITE"
        printf 'Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg\n'
        if [ "$sec" != "-" ]; then
            printf '\nTypes: deb\nURIs: %s\nSuites: %s-security\nComponents: main\n' "$sec" "$SUITE"
            printf 'Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg\n'
        fi
    } >"$ROOT/etc/apt/sources.list.d/debian.sources"
    cat >"$ROOT/etc/apt/apt.conf.d/99micropattern" <<'EOF'
// written by MicroPattern's tools/debian13_root.sh
APT::Install-Recommends "false";
APT::Install-Suggests "false";
Acquire::Languages "none";
Acquire::Check-Valid-Until "false";
Acquire::IndexTargets::deb::DEP-11 { DefaultEnabled "false"; };
Acquire::IndexTargets::deb::DEP-11-icons { DefaultEnabled "false"; };
EOF
    # no daemons started by maintainer scripts inside the root
    printf '#!/bin/sh\nexit 101\n' >"$ROOT/usr/sbin/policy-rc.d"
    chmod 755 "$ROOT/usr/sbin/policy-rc.d"
    date -u +%Y-%m-%dT%H:%M:%SZ >"$ROOT/$BOOTSTRAP_MARK"
}

root_apt() { in_root --private-tmp --env DEBIAN_FRONTEND=noninteractive -- "$@"; }

cmd_ensure() {
    need_root
    local want have
    want=$(wanted_spec)
    if [ -f "$ROOT/$BOOTSTRAP_MARK" ] && have=$(stamp_spec) && [ "$have" = "$want" ]; then
        return 0                                   # fast path: nothing to do, no apt
    fi
    # one builder at a time (two CI runs on one machine): wait, then look again
    mkdir -p "$(dirname "$ROOT")"
    exec 9>"$ROOT.lock"
    flock 9
    if [ -f "$ROOT/$BOOTSTRAP_MARK" ] && have=$(stamp_spec) && [ "$have" = "$want" ]; then
        return 0
    fi
    local t0=$SECONDS
    bootstrap_root
    cp -L /etc/resolv.conf "$ROOT/etc/resolv.conf" 2>/dev/null || true
    root_apt dpkg --configure -a          # finishes an install that was interrupted
    root_apt apt-get update -q
    local required=() optional_present=() optional_absent=() spec pkg
    for spec in "${PACKAGES[@]}"; do
        pkg=${spec%\?}
        if [ "$pkg" != "$spec" ]; then
            local policy
            policy=$(root_apt apt-cache policy "$pkg" 2>/dev/null || true)
            if grep -q '^  Candidate: [^(]' <<<"$policy"; then
                optional_present+=("$pkg")
            else
                optional_absent+=("$pkg")
                say "$pkg: $SUITE has no such package; not installed"
            fi
        else
            required+=("$pkg")
        fi
    done
    local all=("${required[@]}" "${optional_present[@]+"${optional_present[@]}"}") missing=()
    for pkg in "${all[@]}"; do
        # shellcheck disable=SC2016   # ${Status} is dpkg-query's, not the shell's
        if [ "$(root_apt dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)" != \
             "install ok installed" ]; then
            missing+=("$pkg")
        fi
    done
    if [ "${#missing[@]}" -gt 0 ]; then
        say "installing in the root: ${missing[*]}"
        root_apt apt-get install -y --no-install-recommends "${missing[@]}"
        root_apt apt-get clean
    fi
    {
        echo "# MicroPattern $SUITE root: package list asked for (a trailing ? = only if $SUITE has it)"
        echo "# installed: ${all[*]}"
        [ "${#optional_absent[@]}" -eq 0 ] || echo "# absent from $SUITE: ${optional_absent[*]}"
        echo "# written $(date -u +%Y-%m-%dT%H:%M:%SZ) after $((SECONDS - t0)) s"
        printf '%s\n' "$want"
    } >"$ROOT/$STAMP_NAME.new"
    mv "$ROOT/$STAMP_NAME.new" "$ROOT/$STAMP_NAME"
    say "root ready: $ROOT ($((SECONDS - t0)) s)"
}

cmd_run() {
    need_root
    [ -f "$ROOT/$STAMP_NAME" ] || die "$ROOT is not set up: run '$0 --root $ROOT ensure' first"
    local opts=()
    while [ "$#" -gt 0 ]; do
        case "$1" in
            --bind|--env) [ "$#" -ge 2 ] || die "$1 needs a value"; opts+=("$1" "$2"); shift 2 ;;
            --bind=*|--env=*) opts+=("${1%%=*}" "${1#*=}"); shift ;;
            --private-tmp) opts+=("$1"); shift ;;
            --) shift; break ;;
            *) die "run: unknown option '$1' (the command goes after --)" ;;
        esac
    done
    [ "$#" -gt 0 ] || die "run: no command (run [--bind H:T] -- CMD ...)"
    in_root "${opts[@]+"${opts[@]}"}" -- "$@"
}

VERSIONS_PY='
import glob, os, sys
libs = [d for d in ("/usr/lib/freecad-python3/lib", "/usr/lib/freecad/lib")
        if glob.glob(os.path.join(d, "FreeCAD*.so"))]
print("FreeCAD lib dir:", " ".join(libs) or "(not found)")
sys.path.extend(libs)
import FreeCAD, Part
v = FreeCAD.Version()
print("FreeCAD:", ".".join(v[:3]), (v[3] if len(v) > 3 else "").strip())
print("Python:", sys.version.split()[0], sys.executable)
import numpy
print("numpy:", numpy.__version__)
print("OpenCASCADE:", Part.OCC_VERSION)
'

cmd_versions() {
    need_root
    [ -f "$ROOT/$STAMP_NAME" ] || die "$ROOT is not set up: run '$0 --root $ROOT ensure' first"
    in_root --private-tmp -- /usr/bin/python3 -c "$VERSIONS_PY"
    grep '^# ' "$ROOT/$STAMP_NAME" | sed 's/^# /root: /'
}

# ---- main -----------------------------------------------------------------------
while [ "$#" -gt 0 ]; do
    case "$1" in
        --root) [ "$#" -ge 2 ] || die "--root needs a directory"; ROOT=$2; shift 2 ;;
        --root=*) ROOT=${1#*=}; shift ;;
        -h|--help) usage; exit 0 ;;
        *) break ;;
    esac
done
[ "$#" -gt 0 ] || { usage >&2; exit 2; }
case "$ROOT" in /*) ;; *) ROOT=$(pwd)/$ROOT ;; esac
ROOT=${ROOT%/}
if [ -z "$ROOT" ] || [ "$ROOT" = / ]; then die "refusing to use / as the root"; fi
sub=$1; shift
case "$sub" in
    ensure) [ "$#" -eq 0 ] || die "ensure takes no arguments"; cmd_ensure ;;
    run) cmd_run "$@" ;;
    versions) cmd_versions ;;
    *) usage >&2; die "unknown command '$sub'" ;;
esac
