#!/usr/bin/python3
"""The launcher's session logic (sil/launch) against stand-in programs (ctest sil_launch_session;
no bus): the --ready-fd handshake, a program that dies, hangs or closes the fd before it is
ready named with its stderr tail, the ordered stop (SIGTERM, SIGKILL after the grace), the
deadline, and the parser of the kernel's CAN receive lists on a listing taken from the VM's
kernel (6.1). The stand-ins speak only the --ready-fd contract; the real programs are run by
the other sil tests."""
import os
import signal
import sys
import tempfile
import textwrap
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "sil"))
from launch import BusSession, LaunchError, candump  # noqa: E402

fails = 0


def check(ok, what):
    global fails
    print(("ok   " if ok else "FAIL ") + what)
    fails += not ok


tmp = tempfile.mkdtemp(prefix="launch-session.")
# A stand-in: BEHAVIOUR is ready | die | hang | close | stubborn (ready, then ignores SIGTERM).
fake = os.path.join(tmp, "fake")
with open(fake, "w") as fh:
    fh.write(textwrap.dedent("""\
        #!/usr/bin/python3
        import os, signal, sys, time
        how = sys.argv[1]
        fd = int(sys.argv[sys.argv.index("--ready-fd") + 1]) if "--ready-fd" in sys.argv else None
        print(f"fake {how}: starting", file=sys.stderr, flush=True)
        if how == "die":
            print("fake: cannot open vcan9: No such device", file=sys.stderr)
            sys.exit(3)
        if how == "close":
            os.close(fd)
            time.sleep(0.2)
            sys.exit(4)
        if how == "hang":
            time.sleep(60)
        if how == "stubborn":
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        time.sleep(0.1)
        if fd is not None:
            os.write(fd, b"ready\\n")
            os.close(fd)
        if how == "short":
            time.sleep(0.3)
            sys.exit(0)
        time.sleep(60)
        """))
os.chmod(fake, 0o755)
out = os.path.join(tmp, "out")

# Handshake, order, stop.
with BusSession(out, grace_s=0.5, log=open(os.devnull, "w")) as s:
    t0 = time.monotonic()
    a = s.start("firmware", [fake, "ready"], stderr=f"{out}/fw.log")
    check(a.t_ready is not None and a.t_ready - t0 >= 0.1 and a.alive(),
          f"start() returns once 'ready' arrived ({a.t_ready - t0:.3f} s, >= the stand-in's 0.1 s)")
    check(a.argv[-2] == "--ready-fd", f"--ready-fd N appended: {a.argv[1:]}")
    b = s.start("proxy", [fake, "stubborn"], stderr=f"{out}/proxy.log")
    c = s.start("plant", [fake, "short"], stderr=f"{out}/plant.log")
    ended, early = s.run_until([c], deadline_s=10, watch=[a])
    check(ended and c.returncode == 0 and early is None, "run_until: the plant ended by itself, exit 0")
    d = s.start("injector", [fake, "hang"], ready=None)
    ended, _ = s.run_until([d], deadline_s=0.3)
    check(not ended and d.stopped_by == "SIGTERM" and d.returncode == -signal.SIGTERM,
          f"run_until: deadline stops what still runs (rc {d.returncode})")
t0 = time.monotonic()
check(a.returncode == -signal.SIGTERM and a.stopped_by == "SIGTERM", f"firmware stopped by SIGTERM ({a.returncode})")
check(b.returncode == -signal.SIGKILL and b.stopped_by == "SIGKILL",
      f"a program that ignores SIGTERM is SIGKILLed after the grace ({b.returncode})")
st = s.stats()
check([p["role"] for p in st["procs"]] == ["firmware", "proxy", "plant", "injector"]
      and all(p["rc"] is not None for p in st["procs"]), "stats: every program with its exit code")

# --sched-fifo / --mlockall passed through on request: the session's priority or the role's.
with BusSession(out, sched_fifo=80, mlockall=True, log=open(os.devnull, "w")) as s:
    r1 = s.start("plant", [fake, "short"], rt=True)
    r2 = s.start("proxy", [fake, "short"], rt=40)
    r3 = s.start("injector", [fake, "short"], ready=None)
check(r1.argv[2:6] == ["--sched-fifo", "80", "--mlockall", "--ready-fd"],
      f"rt=True: the session's priority and mlockall ({r1.argv[2:]})")
check(r2.argv[2:5] == ["--sched-fifo", "40", "--mlockall"], f"rt=40: the role's own priority ({r2.argv[2:]})")
check(r3.argv[2:] == [], f"rt not asked: nothing appended ({r3.argv[2:]})")

# Failures to start, named with the stderr tail.
def failure(how, want, **kw):
    with BusSession(out, grace_s=0.5, log=open(os.devnull, "w")) as s2:
        try:
            s2.start("firmware", [fake, how] if how else ["/nonexistent/imptrack-fw-sil"],
                     stderr=f"{out}/{how or 'missing'}.log", **kw)
        except LaunchError as e:
            msg = str(e)
            check(all(w in msg for w in want), f"{how or 'missing binary'}: {msg.splitlines()[0]}"
                  + (f" / {msg.splitlines()[-1].strip()}" if len(msg.splitlines()) > 1 else ""))
            return
    check(False, f"{how}: no LaunchError")


failure("die", ["firmware (fake)", "exited before it was ready (exit 3)", "cannot open vcan9"])
failure("close", ["firmware (fake)", "closed --ready-fd without \"ready\"", "exit 4"])
failure("hang", ["firmware (fake)", "not ready after 2 s"], ready_timeout_s=2)
failure(None, ["firmware (imptrack-fw-sil)", "cannot be started"])

# The kernel's receive lists, as the VM's kernel prints them (two candumps on vcan0, one with an
# error filter, one socket on vcan1).
pc = os.path.join(tmp, "proc-can")
os.makedirs(pc)
hdr = "  device   can_id   can_mask      function          userdata       matches  ident\n"
with open(f"{pc}/rcvlist_all", "w") as fh:
    fh.write("\nreceive list 'rx_all':\n  (any: no entry)\n" + hdr +
             "   vcan0     000    00000000  00000000a8590d4d  000000004bfeb0de         7  raw\n"
             "   vcan0     000    00000000  00000000a8590d4d  00000000de6839c9         1  raw\n" + hdr +
             "   vcan1     000    00000000  00000000a8590d4d  000000003cf76ccd         2  raw\n")
with open(f"{pc}/rcvlist_err", "w") as fh:
    fh.write("\nreceive list 'rx_err':\n  (any: no entry)\n" + hdr +
             "   vcan0     000    1fffffff  00000000a8590d4d  000000004bfeb0de         5  raw\n"
             "  (vcan1: no entry)\n")
with open(f"{pc}/rcvlist_sff", "w") as fh:
    fh.write("\nreceive list 'rx_sff':\n  (any: no entry)\n  (vcan0: no entry)\n")
rcv = candump.receivers(pc)
check(len(rcv) == 4 and candump.available(pc), f"receive lists parsed: {len(rcv)} receivers")
before = {("vcan0", "000000004bfeb0de")}
found, _ = candump.new_raw_sockets(before, ["vcan0", "vcan1", "vcan2"], pc)
check(found == {"vcan0": {"00000000de6839c9"}, "vcan1": {"000000003cf76ccd"}, "vcan2": set()},
      f"new sockets per interface: {found}")
check(candump.delivered({"000000004bfeb0de"}, rcv) == 12, "delivered: matches summed over a socket's filters")
check(candump.iface_of("vcan0,0:0,#FFFFFFFF") == "vcan0", "interface of a candump filter argument")
check(not candump.available(os.path.join(tmp, "none")), "no receive lists: not available")
print(f"launch session: {fails} failure(s)")
sys.exit(1 if fails else 0)
