#!/bin/sh
# /init of the drivectl test VM: the host's root read-only under a tmpfs overlay.
export PATH=/bin:/sbin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
for m in $(cat /modules/order); do
    insmod "/modules/$m.ko" || echo "vcan-vm: insmod $m failed"
done
mkdir -p /lower /rw /newroot
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 hostroot /lower || echo "vcan-vm: no host root"
mount -t tmpfs -o size=1536m tmpfs /rw
mkdir -p /rw/upper /rw/work
mount -t overlay overlay -o lowerdir=/lower,upperdir=/rw/upper,workdir=/rw/work /newroot
mkdir -p /newroot/vmio
mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 vmio /newroot/vmio
mode=$(sed -n 's/.*drivectl\.mode=\([a-z]*\).*/\1/p' /proc/cmdline)
if [ "$mode" = systemd ]; then
    # let the test prepare the root (unit files), then hand over to systemd as PID 1
    mount -t proc proc /newroot/proc
    chroot /newroot /bin/sh /vmio/prepare.sh > /newroot/vmio/prepare.log 2>&1
    umount /newroot/proc
    umount /proc /sys
    mount --move /dev /newroot/dev
    exec switch_root /newroot /lib/systemd/systemd
fi
mount -t proc proc /newroot/proc
mount -t sysfs sysfs /newroot/sys
mount -t devtmpfs devtmpfs /newroot/dev
mount -t tmpfs tmpfs /newroot/run
mount -t tmpfs tmpfs /newroot/dev/shm 2>/dev/null
chroot /newroot /bin/sh /vmio/cmd.sh > /newroot/vmio/output 2>&1
echo $? > /newroot/vmio/rc
sync
poweroff -f
