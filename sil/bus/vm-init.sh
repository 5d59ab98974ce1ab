#!/bin/sh
# /init of the with-vcan VM initramfs (busybox-static). Not run on the host.
#
# Loads CAN + virtio/9p modules (list in /modules.order), mounts the job share (tag "job") and
# reads /job/config, creates and raises the vcan interfaces, mounts the host root read-only over
# 9p (tag "host") with the writable exports on top at their host paths, chroots and runs the job
# script with stdout on ttyS1 and stderr on ttyS2 (the console, ttyS0, is the host's console
# log), writes the exit status to the job share and powers off. Any failure powers off too: the
# host notices the missing status file and points to the console log.
export PATH=/bin:/sbin

say() { echo "imptrack-vm: $*"; }
die() {
  say "FATAL: $*"
  [ -d /job/. ] && echo "$*" > /job/vm-error 2>/dev/null
  sync
  poweroff -f
  sleep 5
}

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
# What udev or systemd would add: without /dev/fd, bash process substitution (`< <(cmd)`, used
# by tools/run-sil) fails in the guest with "/dev/fd/63: No such file or directory".
ln -sf /proc/self/fd /dev/fd
ln -sf /proc/self/fd/0 /dev/stdin
ln -sf /proc/self/fd/1 /dev/stdout
ln -sf /proc/self/fd/2 /dev/stderr

while read -r m; do
  [ -n "$m" ] || continue
  insmod "/modules/$m.ko" || die "insmod $m failed"
done < /modules.order

P9="trans=virtio,version=9p2000.L,msize=262144"
mkdir -p /job /newroot
mount -t 9p -o "$P9" job /job || die "cannot mount the job share"
. /job/config || die "cannot read /job/config"
say "booted, uptime $(cut -d' ' -f1 /proc/uptime) s"

ip link set lo up
for i in $(echo "$IFACES" | tr ',' ' '); do
  ip link add dev "$i" type vcan || die "ip link add dev $i type vcan failed"
  ip link set "$i" up || die "ip link set $i up failed"
done

# with-vcan --sched throughput: a woken task does not preempt the running one (see with-vcan).
if [ "${SCHED:-latency}" = throughput ]; then
  mount -t debugfs debugfs /sys/kernel/debug 2>/dev/null
  echo NO_WAKEUP_PREEMPTION > /sys/kernel/debug/sched/features \
    || die "--sched throughput: cannot write /sys/kernel/debug/sched/features (a kernel without CONFIG_SCHED_DEBUG?)"
fi
mount -t 9p -o "$P9,ro,cache=loose" host /newroot || die "cannot mount the host root"
mount -t proc proc /newroot/proc || die "mount /proc"
mount -o rbind /sys /newroot/sys || die "mount /sys"
mount -o bind /dev /newroot/dev || die "mount /dev"
mkdir -p /dev/pts /dev/shm
mount -t devpts devpts /newroot/dev/pts 2>/dev/null
mount -t tmpfs tmpfs /newroot/dev/shm 2>/dev/null
# /tmp is a fresh writable tmpfs, but what the host had in /tmp stays visible (read-only, each
# top-level entry bound back in): a checkout or build tree under /tmp must work in the guest.
mkdir -p /hosttmp
mount -o bind /newroot/tmp /hosttmp 2>/dev/null
for d in /tmp /run /var/tmp; do
  mount -t tmpfs -o mode=1777 tmpfs "/newroot$d" 2>/dev/null
done
for e in /hosttmp/* /hosttmp/.[!.]*; do
  [ -e "$e" ] || continue
  t="/newroot/tmp/${e#/hosttmp/}"
  if [ -d "$e" ]; then mkdir -p "$t"; else : > "$t"; fi
  mount -o bind "$e" "$t" 2>/dev/null
done

# Writable exports, each at its host path ("tag path" lines); the job share last.
while read -r tag path; do
  [ -n "$tag" ] || continue
  mkdir -p "/newroot$path" 2>/dev/null
  mount -t 9p -o "$P9" "$tag" "/newroot$path" || die "cannot mount $tag at $path"
done < /job/mounts
mkdir -p "/newroot$JOBDIR" 2>/dev/null
mount -o bind /job "/newroot$JOBDIR" || die "cannot mount the job share at $JOBDIR"

stty -F /dev/ttyS1 raw -echo 2>/dev/null
stty -F /dev/ttyS2 raw -echo 2>/dev/null
: > /job/booted
say "running job, uptime $(cut -d' ' -f1 /proc/uptime) s"
chroot /newroot /bin/bash "$JOBDIR/run.sh" < /dev/null > /dev/ttyS1 2> /dev/ttyS2
echo "$?" > /job/init-rc
say "job done, uptime $(cut -d' ' -f1 /proc/uptime) s"
sync
poweroff -f
sleep 5
