#!/bin/sh
# Install dgui as a systemd service: user/group dgui, the binary, /etc/dgui, the units.
# Idempotent: re-running changes only what differs, and never overwrites an edited
# /etc/dgui/dgui.toml (a changed default goes to dgui.toml.dist beside it).
#
#   systemd/install.sh [--dry-run] [--binary PATH] [--with-sim] [--no-enable] [--root DIR]
#
#   --dry-run     print what would be done, change nothing
#   --binary      the dgui executable (default: target/release/dgui, else target/debug/dgui)
#   --with-sim    also install and enable dgui-sim-robot.service (bench without the arm)
#   --no-enable   install files only
#   --root DIR    stage into DIR (packaging, tests): no users, no ownership, no systemctl
set -eu

here=$(cd "$(dirname "$0")" && pwd)
repo=$(dirname "$here")
dry=0 sim=0 enable=1 root="" binary=""

while [ $# -gt 0 ]; do
    case "$1" in
        --dry-run) dry=1 ;;
        --with-sim) sim=1 ;;
        --no-enable) enable=0 ;;
        --binary) shift; binary=${1:?--binary needs a path} ;;
        --root) shift; root=${1:?--root needs a directory} ;;
        -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "install.sh: unknown option $1" >&2; exit 2 ;;
    esac
    shift
done

if [ -z "$binary" ]; then
    for b in "$repo/target/release/dgui" "$repo/target/debug/dgui"; do
        if [ -x "$b" ]; then binary=$b; break; fi
    done
fi
[ -n "$binary" ] && [ -x "$binary" ] || { echo "install.sh: no dgui binary (cargo build --release, or --binary PATH)" >&2; exit 1; }
[ "$dry" = 1 ] || [ -n "$root" ] || [ "$(id -u)" = 0 ] || { echo "install.sh: run as root (or --dry-run)" >&2; exit 1; }

bin_dir="$root/usr/local/bin"
etc_dir="$root/etc/dgui"
unit_dir="$root/etc/systemd/system"

act() {
    echo "+ $*"
    [ "$dry" = 1 ] || "$@"
}
note() { echo "= $*"; }

# Installs $1 as $2 with mode $3 unless identical.
put() {
    if [ -f "$2" ] && cmp -s "$1" "$2"; then
        note "unchanged $2"
    else
        act install -D -m "$3" "$1" "$2"
    fi
}

owner() {
    [ -z "$root" ] || return 0
    if [ "$(stat -c %U:%G "$2" 2>/dev/null)" = "$1" ]; then return 0; fi
    act chown "$1" "$2"
}

# 1. user and group (system accounts, no login, no home)
if [ -n "$root" ]; then
    note "staging into $root: user/group dgui not created"
else
    if getent group dgui >/dev/null; then note "group dgui exists"; else act groupadd --system dgui; fi
    if id -u dgui >/dev/null 2>&1; then note "user dgui exists"; else
        act useradd --system --gid dgui --home-dir /nonexistent --no-create-home \
            --shell /usr/sbin/nologin --comment "dgui controller" dgui
    fi
fi

# 2. the binary
put "$binary" "$bin_dir/dgui" 0755

# 3. configuration: root-owned, readable by the service group only
for d in "$etc_dir" "$etc_dir/camera" "$etc_dir/layouts" "$etc_dir/profiles"; do
    if [ -d "$d" ]; then note "exists $d"; else act install -d -m 0750 "$d"; fi
    owner root:dgui "$d"
done
# The shipped layout, profile and camera calibration the default dgui.toml names; an
# integrator's own files (edited or added) are never overwritten.
for f in camera/tobii-g2-1080p.toml layouts/default.toml layouts/ojoy.csv profiles/default.toml; do
    if [ -f "$etc_dir/$f" ]; then
        note "keeping $etc_dir/$f"
    else
        act install -m 0640 "$repo/config/$f" "$etc_dir/$f"
        owner root:dgui "$etc_dir/$f"
    fi
done
if [ ! -f "$etc_dir/dgui.toml" ]; then
    act install -m 0640 "$repo/config/dgui.toml" "$etc_dir/dgui.toml"
    owner root:dgui "$etc_dir/dgui.toml"
elif cmp -s "$repo/config/dgui.toml" "$etc_dir/dgui.toml"; then
    note "unchanged $etc_dir/dgui.toml"
else
    note "keeping the edited $etc_dir/dgui.toml; new defaults go to dgui.toml.dist"
    put "$repo/config/dgui.toml" "$etc_dir/dgui.toml.dist" 0640
fi

# 4. units
put "$here/dgui.service" "$unit_dir/dgui.service" 0644
if [ "$sim" = 1 ]; then put "$here/dgui-sim-robot.service" "$unit_dir/dgui-sim-robot.service" 0644; fi

# 5. enable
units="dgui.service"
[ "$sim" = 0 ] || units="$units dgui-sim-robot.service"
if [ -n "$root" ]; then
    note "staging: systemctl skipped"
elif [ "$enable" = 1 ]; then
    if [ -d /run/systemd/system ]; then
        act systemctl daemon-reload
        # shellcheck disable=SC2086
        act systemctl enable $units
    else
        # shellcheck disable=SC2086
        act systemctl --root=/ enable $units
        note "systemd is not running here: enabled for the next boot"
    fi
fi

# 6. what is still missing before the service can start
if [ "$dry" = 0 ]; then
    if "$bin_dir/dgui" check-config --quiet "$etc_dir/dgui.toml"; then
        note "configuration OK"
    else
        note "the service will refuse to start until the errors above are fixed"
        note "(write this site's [robot] address and [cage] min/max; each pair of glasses needs its calibration in $etc_dir/camera, the printed layout in $etc_dir/interface)"
    fi
fi
note "caregivers using 'dgui ctl' need the group: usermod -aG dgui USER"
note "start: systemctl start dgui   logs: journalctl -u dgui -f   status: dgui ctl -H status"
