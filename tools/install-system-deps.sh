#!/bin/sh
# Debian packages the VM tests need (QEMU, busybox-static, cpio, can-utils).
# As root (CI is): install what is missing.  Otherwise say why they will be skipped.
set -u
need=""
for pkg in qemu-system-x86 busybox-static cpio can-utils; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need="$need $pkg"
done
[ -z "$need" ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "install-system-deps: not root (or no apt-get): the VM tests will be skipped; missing:$need"
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
echo "install-system-deps: apt-get install$need"
apt-get install -y -q $need >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q $need >/dev/null; }
