#!/usr/bin/env python3
"""Run a command inside a small QEMU VM whose kernel has vcan, with vcan0 up.

    python3 tools/vcan-vm/vcan_vm.py run [--timeout S] -- COMMAND ...
    python3 tools/vcan-vm/vcan_vm.py build

The VM boots a stock Debian kernel (``apt-get download`` of the package that
linux-image-amd64 depends on, unpacked with ``dpkg -x``, cached under
.cache/vcan-vm/) with an initramfs of busybox and the virtio, 9p, overlay and
CAN modules.  This machine's root is shared read-only over 9p under a tmpfs
overlay, so the guest runs the same checkout and venv at the same paths; a
second, writable 9p export carries the command in and its output and exit
status out.  TCG (software emulation), ``-net none``.  Stdlib only.

``run_in_vm`` raises ``Unavailable`` (with the reason) when the VM cannot be
had here: no root to install the Debian packages, or no package registry.
"""

from __future__ import annotations

import argparse
import gzip
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
CACHE = ROOT / ".cache" / "vcan-vm"
PACKAGES = {"qemu-system-x86_64": "qemu-system-x86", "cpio": "cpio", "candump": "can-utils"}
BUSYBOX = Path("/bin/busybox")  # from busybox-static
MODULES = (
    "virtio_ring",
    "virtio",
    "virtio_pci_modern_dev",
    "virtio_pci_legacy_dev",
    "virtio_pci",
    "9pnet",
    "9pnet_virtio",
    "netfs",
    "fscache",
    "9p",
    "overlay",
    "can",
    "can-raw",
    "can-dev",
    "vcan",
)
QEMU_FLAGS = (
    "-accel",
    "tcg,thread=multi",
    "-cpu",
    "max",
    "-m",
    "2048",
    "-smp",
    "2",
    "-nographic",
    "-no-reboot",
    "-net",
    "none",
)


class Unavailable(RuntimeError):
    """The VM cannot run on this machine (the message says why)."""


@dataclass(frozen=True)
class Result:
    returncode: int
    output: str
    console: str
    seconds: float


def _run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, check=True, text=True, capture_output=True, **kw)  # type: ignore[call-overload,no-any-return]


def ensure_packages() -> None:
    missing = [pkg for tool, pkg in PACKAGES.items() if shutil.which(tool) is None]
    if not _is_static(BUSYBOX):
        missing.append("busybox-static")
    if not missing:
        return
    if os.geteuid() != 0:
        raise Unavailable(f"needs Debian packages {' '.join(missing)} and root to install them")
    try:
        _run(
            ["apt-get", "install", "-y", "-q", *missing],
            env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
        )
    except subprocess.CalledProcessError as exc:
        try:
            _run(["apt-get", "update", "-q"])
            _run(
                ["apt-get", "install", "-y", "-q", *missing],
                env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
            )
        except subprocess.CalledProcessError:
            raise Unavailable(
                f"apt-get install {' '.join(missing)} failed: {exc.stderr.strip()[-300:]}"
            ) from None


def _is_static(path: Path) -> bool:
    if not path.exists():
        return False
    out = (
        subprocess.run(["file", "-L", str(path)], text=True, capture_output=True).stdout
        if shutil.which("file")
        else ""
    )
    if out:
        return "statically linked" in out or "static-pie" in out
    ldd = subprocess.run(["ldd", str(path)], text=True, capture_output=True)
    return "not a dynamic executable" in (ldd.stdout + ldd.stderr)


def kernel() -> tuple[Path, Path]:
    """(vmlinuz, modules dir) of the kernel linux-image-amd64 depends on, cached."""
    depends = _run(["apt-cache", "depends", "linux-image-amd64"]).stdout
    names = [line.split(":", 1)[1].strip() for line in depends.splitlines() if "Depends:" in line]
    image = next((n for n in names if n.startswith("linux-image-")), None)
    if image is None:
        raise Unavailable(f"apt-cache depends linux-image-amd64 names no kernel: {depends!r}")
    unpacked = CACHE / image
    release = image.removeprefix("linux-image-")
    vmlinuz = unpacked / "boot" / f"vmlinuz-{release}"
    modules = unpacked / "lib" / "modules" / release / "kernel"
    if vmlinuz.exists() and modules.exists():
        return vmlinuz, modules
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        try:
            _run(["apt-get", "download", image], cwd=tmp)
        except subprocess.CalledProcessError as exc:
            raise Unavailable(
                f"apt-get download {image} failed: {exc.stderr.strip()[-300:]}"
            ) from None
        deb = next(Path(tmp).glob("*.deb"))
        part = CACHE / f"{image}.partial"
        shutil.rmtree(part, ignore_errors=True)
        _run(["dpkg", "-x", str(deb), str(part)])
        part.rename(unpacked)
    return vmlinuz, modules


def initramfs(modules: Path) -> Path:
    """busybox, the modules in load order and /init, as a gzipped newc cpio (cached)."""
    out = CACHE / f"initramfs-{modules.parent.name}-{_digest()}.cpio.gz"
    if out.exists():
        return out
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        top = Path(tmp)
        for d in ("bin", "sbin", "proc", "sys", "dev", "modules"):
            (top / d).mkdir()
        shutil.copy2(BUSYBOX, top / "bin" / "busybox")
        applets = (
            "sh",
            "mount",
            "umount",
            "insmod",
            "mkdir",
            "cat",
            "sed",
            "chroot",
            "switch_root",
            "poweroff",
            "sync",
            "echo",
        )
        for applet in applets:
            (top / "bin" / applet).symlink_to("busybox")
        for name in MODULES:
            found = next(modules.rglob(f"{name}.ko"), None)
            if found is None:
                raise Unavailable(f"the kernel has no module {name}.ko")
            shutil.copy2(found, top / "modules" / f"{name}.ko")
        (top / "modules" / "order").write_text("\n".join(MODULES) + "\n")
        init = top / "init"
        shutil.copy2(HERE / "init.sh", init)
        init.chmod(0o755)
        files = sorted(str(p.relative_to(top)) for p in top.rglob("*"))
        cpio = subprocess.run(
            ["cpio", "-o", "-H", "newc", "--quiet"],
            cwd=top,
            input="\n".join(files).encode(),
            capture_output=True,
            check=True,
        ).stdout
        tmp_out = out.with_suffix(".partial")
        tmp_out.write_bytes(gzip.compress(cpio))
        tmp_out.rename(out)
    return out


def _digest() -> str:
    import hashlib

    h = hashlib.sha256((HERE / "init.sh").read_bytes() + "\n".join(MODULES).encode())
    return h.hexdigest()[:12]


def build() -> tuple[Path, Path]:
    ensure_packages()
    vmlinuz, modules = kernel()
    return vmlinuz, initramfs(modules)


SYSTEMD_MASK = (
    "systemd-tmpfiles-setup.service",
    "systemd-tmpfiles-setup-dev.service",
    "systemd-tmpfiles-clean.timer",
    "systemd-update-utmp.service",
    "systemd-random-seed.service",
    "systemd-journal-flush.service",
    "apt-daily.timer",
    "apt-daily-upgrade.timer",
    "man-db.timer",
    "e2scrub_all.timer",
    "fstrim.timer",
    "getty.target",
    "serial-getty@ttyS0.service",
    "systemd-logind.service",
    "cron.service",
    "systemd-networkd.service",
    "systemd-resolved.service",
    "systemd-timesyncd.service",
)


def boot(io_dir: Path, mode: str, timeout_s: float) -> tuple[str, float]:
    """Boot the VM with io_dir as /vmio; return the console output and the seconds taken."""
    vmlinuz, initrd = build()
    cmd = [
        "qemu-system-x86_64",
        *QEMU_FLAGS,
        "-kernel",
        str(vmlinuz),
        "-initrd",
        str(initrd),
        "-append",
        _cmdline(mode),
        "-virtfs",
        "local,path=/,mount_tag=hostroot,security_model=passthrough,readonly=on,multidevs=remap",
        "-virtfs",
        f"local,path={io_dir},mount_tag=vmio,security_model=passthrough,multidevs=remap",
    ]
    start = time.monotonic()
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout_s, stdin=subprocess.DEVNULL
        )
        console = proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as exc:
        console = (
            (exc.stdout or b"").decode(errors="replace")
            if isinstance(exc.stdout, bytes)
            else (exc.stdout or "")
        )
        console += f"\nvcan-vm: timed out after {timeout_s:.0f} s"
    return console, time.monotonic() - start


def _cmdline(mode: str) -> str:
    line = f"console=ttyS0 quiet panic=-1 drivectl.mode={mode}"
    if mode == "systemd":
        line += " systemd.show_status=false"
    return line


def run_systemd_in_vm(prepare: str, test: str, *, timeout_s: float = 600.0) -> tuple[Path, Result]:
    """Boot systemd as PID 1; ``prepare`` runs in the new root first (install units),
    ``test`` runs as the oneshot unit drivectl-vmtest.service, then the VM powers off.

    The default target is drivectl-vmtest.target (basic.target and the test only),
    and the slow units of sysinit are masked, in the VM's own overlay.

    Returns a directory with what the test left in /vmio (the caller deletes it).
    """
    CACHE.mkdir(parents=True, exist_ok=True)
    io_dir = Path(tempfile.mkdtemp(dir=CACHE, prefix="systemd-"))
    (io_dir / "prepare.sh").write_text(
        "set -e\n"
        f"{prepare}\n"
        "cd /etc/systemd/system\n"
        + "".join(f"ln -sf /dev/null {u}\n" for u in SYSTEMD_MASK)
        + "cat > drivectl-vmtest.target <<'UNIT'\n"
        "[Unit]\nDescription=drivectl VM test (boots nothing else)\n"
        "Requires=basic.target drivectl-vmtest.service\nAfter=basic.target\nAllowIsolate=yes\n"
        "UNIT\n"
        "cat > drivectl-vmtest.service <<'UNIT'\n"
        "[Unit]\nDescription=drivectl VM test\nAfter=basic.target systemd-journald.service\n"
        "[Service]\nType=oneshot\nExecStart=/bin/sh /vmio/test.sh\n"
        "UNIT\n"
        "ln -sf /etc/systemd/system/drivectl-vmtest.target default.target\n"
    )
    (io_dir / "test.sh").write_text(
        "export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin\n"
        f"cd {shlex.quote(str(ROOT))}\n"
        f"( {test}\n) > /vmio/output 2>&1\n"
        "echo $? > /vmio/rc\nsync\nsystemctl poweroff --force --force\n"
    )
    console, seconds = boot(io_dir, "systemd", timeout_s)
    rc_file = io_dir / "rc"
    output = (io_dir / "output").read_text(errors="replace") if (io_dir / "output").exists() else ""
    rc = int(rc_file.read_text().strip()) if rc_file.exists() else 124
    return io_dir, Result(rc, output, console, seconds)


def run_in_vm(
    command: str, *, timeout_s: float = 600.0, env: dict[str, str] | None = None
) -> Result:
    """Run a shell command in the VM, in this checkout, with vcan0 up."""
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE, prefix="run-") as tmp:
        io_dir = Path(tmp)
        exports = "".join(f"export {k}={shlex.quote(v)}\n" for k, v in (env or {}).items())
        (io_dir / "cmd.sh").write_text(
            "export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin\n"
            "export HOME=/root DRIVECTL_IN_VM=1\n"
            f"{exports}"
            "ip link add dev vcan0 type vcan && ip link set up vcan0 || exit 97\n"
            f"cd {shlex.quote(str(ROOT))} || exit 98\n"
            f"{command}\n"
        )
        console, seconds = boot(io_dir, "cmd", timeout_s)
        rc_file = io_dir / "rc"
        output = (
            (io_dir / "output").read_text(errors="replace") if (io_dir / "output").exists() else ""
        )
        rc = int(rc_file.read_text().strip()) if rc_file.exists() else 124
        return Result(rc, output, console, seconds)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("build", help="fetch the kernel and build the initramfs (cached)")
    run = sub.add_parser("run", help="run a command in the VM with vcan0 up")
    run.add_argument("--timeout", type=float, default=900.0)
    run.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    try:
        if args.what == "build":
            print(*build(), sep="\n")
            return 0
        command = args.command[1:] if args.command[:1] == ["--"] else args.command
        result = run_in_vm(shlex.join(command), timeout_s=args.timeout)
    except Unavailable as exc:
        print(f"vcan-vm: unavailable: {exc}", file=sys.stderr)
        return 77
    sys.stdout.write(result.output)
    if result.returncode == 124:
        sys.stderr.write(result.console[-4000:])
    print(f"vcan-vm: exit {result.returncode} after {result.seconds:.1f} s", file=sys.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
