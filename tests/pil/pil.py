#!/usr/bin/env python3
"""Processor-in-the-loop (PIL) harness for the MCU images (ctest label `pil`).

  pil.py build    --source DIR --target T                 cross-build preset T (configure if needed)
  pil.py compare  --source DIR --target T --machine M --host-tool EXE
                  run the image in qemu-system-arm on a generated input sequence and compare its
                  command sequence with the host build, bit for bit
  pil.py count    --source DIR --target T --machine M --host-tool EXE
                  count instructions per control step / cycle in a QEMU execution trace
  pil.py symbols  --source DIR --target T                 no heap/stdio/exception symbols in the image
  pil.py probes   --source DIR --target T                 the link probes must fail to link

--policy short runs the Cortex-M0+ short-coefficient image (imptrack_pil_cortex-m0plus-short.elf)
instead of the exact-policy reference image; its results go to build/<T>/pil-short/<M>/.
--elf IMAGE measures another image of the same target (experiments). Results go to build/<T>/pil/<M>/ (input.bin, expected.bin, pil_output.bin, *.json); tools/mcu-report
collects them.

Instruction counting: QEMU 7.2 TCG with -singlestep (one guest instruction per translation
block) and -d exec,nochain logs every executed instruction's PC. The image has global labels
imptrack_pil_step_begin / imptrack_pil_step_end around Controller::step() and the function
control_cycle() around the whole cycle; counts are instructions executed between the labels
(callees such as libgcc's 64-bit helpers included), i.e. instructions, not cycles.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time

MACHINE_CPU = {"mps2-an386": "cortex-m4", "mps2-an385": "cortex-m3", "microbit": "cortex-m0"}
TARGET_SCALAR = {"cortex-m4f": "float", "cortex-m0plus": "fixed"}
STEPS = 1000


def tool(name):
    path = shutil.which(f"arm-none-eabi-{name}")
    if not path:
        sys.exit(f"pil.py: arm-none-eabi-{name} not found (install binutils-arm-none-eabi)")
    return path


def build_dir(src, target):
    return os.path.join(src, "build", target)


ELF_OVERRIDE = None


POLICY = "exact"  # --policy: which image of the target (exact reference or short coefficients)


def image_name(target):
    return f"imptrack_pil_{target}" + ("-short" if POLICY == "short" else "")


def scalar_kind(target):
    return "short" if POLICY == "short" else TARGET_SCALAR[target]


def elf_path(src, target):
    if ELF_OVERRIDE:
        return ELF_OVERRIDE
    return os.path.join(build_dir(src, target), "firmware", "targets", f"{image_name(target)}.elf")


def work_dir(src, target, machine):
    d = os.path.join(build_dir(src, target), "pil-short" if POLICY == "short" else "pil", machine)
    os.makedirs(d, exist_ok=True)
    return d


def run(cmd, **kw):
    return subprocess.run(cmd, text=True, capture_output=True, **kw)


def cmd_build(a):
    bdir = build_dir(a.source, a.target)
    if not os.path.exists(os.path.join(bdir, "build.ninja")):
        r = run(["cmake", "--preset", a.target], cwd=a.source)
        print(r.stdout[-2000:], r.stderr[-4000:])
        if r.returncode != 0:
            sys.exit(f"pil.py: configure of preset {a.target} failed")
    r = run(["cmake", "--build", "--preset", a.target], cwd=a.source)
    print(r.stdout[-3000:], r.stderr[-4000:])
    if r.returncode != 0:
        sys.exit(f"pil.py: build of preset {a.target} failed")
    if not os.path.exists(elf_path(a.source, a.target)):
        sys.exit(f"pil.py: {elf_path(a.source, a.target)} missing after the build")
    return 0


def qemu_cmd(machine, elf, extra=()):
    return ["qemu-system-arm", "-M", machine, "-nographic", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native", "-kernel", elf, *extra]


def prepare(a, wdir, steps):
    scalar = scalar_kind(a.target)
    for args in (["gen", scalar, str(steps), "input.bin"], ["run", "input.bin", "expected.bin"]):
        r = run([a.host_tool, *args], cwd=wdir)
        if r.returncode != 0:
            sys.exit(f"pil.py: pil_host {' '.join(args)} failed: {r.stderr}")
    shutil.copyfile(os.path.join(wdir, "input.bin"), os.path.join(wdir, "pil_input.bin"))
    out = os.path.join(wdir, "pil_output.bin")
    if os.path.exists(out):
        os.remove(out)


def cmd_compare(a):
    elf = elf_path(a.source, a.target)
    wdir = work_dir(a.source, a.target, a.machine)
    prepare(a, wdir, a.steps)
    t0 = time.monotonic()
    r = run(qemu_cmd(a.machine, elf), cwd=wdir, timeout=120)
    seconds = time.monotonic() - t0
    console = (r.stdout + r.stderr).strip()
    print(f"qemu ({a.machine}, {seconds:.2f} s, exit {r.returncode}): {console}")
    if r.returncode != 0 or "status=ok" not in console:
        sys.exit("pil.py: the PIL image failed in QEMU")
    c = run([a.host_tool, "compare", "expected.bin", "pil_output.bin"], cwd=wdir)
    print(c.stdout, c.stderr)
    m = re.search(r"cycle_stack_bytes=(\d+)", console)
    params = run([a.host_tool, "params"]).stdout.strip()
    result = {
        "target": a.target, "machine": a.machine, "cpu": MACHINE_CPU.get(a.machine),
        "scalar": scalar_kind(a.target), "policy": POLICY, "params": params, "steps": a.steps,
        "qemu_seconds": round(seconds, 3), "bit_identical": c.returncode == 0,
        "summary": c.stdout.strip().splitlines()[0] if c.stdout.strip() else "",
        "measured_cycle_stack_bytes": int(m.group(1)) if m else None, "console": console,
    }
    with open(os.path.join(wdir, "compare.json"), "w") as f:
        json.dump(result, f, indent=2)
    return 0 if c.returncode == 0 else 1


def symbols(elf):
    out = run([tool("nm"), "-S", elf]).stdout
    table = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 3:
            table[parts[-1]] = parts[-2]
    return table


def disassembly(elf):
    return run([tool("objdump"), "-d", "--no-show-raw-insn", elf]).stdout


def call_return_address(elf, callee_sym):
    """Addresses of the instructions after each `bl <callee>` (the call's return addresses)."""
    text = disassembly(elf)
    lines = text.splitlines()
    found = set()
    for i, line in enumerate(lines):
        if re.search(r"\bbl\s+[0-9a-f]+ <" + re.escape(callee_sym) + ">", line):
            for nxt in lines[i + 1:]:
                m = re.match(r"\s*([0-9a-f]+):", nxt)
                if m:
                    found.add(int(m.group(1), 16))
                    break
    return found or None


def demangle(counts):
    names = list(counts)
    if not names:
        return {}
    out = run([tool("c++filt")], input="\n".join(names)).stdout.splitlines()
    pretty = {}
    for raw, nice in zip(names, out):
        nice = re.sub(r"\(.*", "", nice.replace("(anonymous namespace)::", ""))
        if "control_cycle" in raw:
            nice = "control_cycle (code inlined into the cycle)"
        pretty[nice] = counts[raw]
    return dict(sorted(pretty.items(), key=lambda kv: -kv[1]))


def cmd_count(a):
    elf = elf_path(a.source, a.target)
    wdir = work_dir(a.source, a.target, a.machine)
    prepare(a, wdir, a.steps)
    syms = symbols(elf)
    nm = run([tool("nm"), elf]).stdout
    addr = {}
    for line in nm.splitlines():
        parts = line.split()
        if len(parts) == 3:
            addr[parts[2]] = int(parts[0], 16) & ~1
    cycle_sym = next((s for s in addr if "control_cycle" in s), None)
    bus_sym = next((s for s in addr if "bus_cycle" in s), None)
    needed = ["imptrack_pil_step_begin", "imptrack_pil_step_end"]
    if cycle_sym is None or bus_sym is None or any(n not in addr for n in needed):
        sys.exit("pil.py: instruction-count labels missing from the image")
    step_begin, step_end = addr["imptrack_pil_step_begin"], addr["imptrack_pil_step_end"]
    cycle_entry, bus_entry = addr[cycle_sym], addr[bus_sym]
    cycle_ret = call_return_address(elf, cycle_sym)
    bus_ret = call_return_address(elf, bus_sym)
    if cycle_ret is None or bus_ret is None:
        sys.exit("pil.py: call of control_cycle / bus_cycle not found in the disassembly")
    crc_sym = next((s for s in addr if "crc_probe" in s), None)
    crc_entry = addr.get(crc_sym)
    crc_ret = call_return_address(elf, crc_sym) if crc_sym else None
    crc_counts, in_crc, n_crc = [], False, 0

    # Per-step status from the host's expected output (disabled / linear / saturated).
    with open(os.path.join(wdir, "expected.bin"), "rb") as f:
        data = f.read()
    statuses = [int.from_bytes(data[32 + 24 * k + 8:32 + 24 * k + 12], "little")
                for k in range(a.steps)]
    # Bus path: COMMAND's ControllerState (bits 48..51) == 2 (running).
    bus_running = [((int.from_bytes(data[32 + 24 * k + 16:32 + 24 * k + 24], "little") >> 48) & 15)
                   == 2 for k in range(a.steps)]
    with open(os.path.join(wdir, "input.bin"), "rb") as f:
        inp = f.read()
    n = 3
    rec = 4 * (n + 4) + 16
    flags = [int.from_bytes(inp[32 + rec * k:32 + rec * k + 4], "little") for k in range(a.steps)]

    text_syms = {}
    for line in nm.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "TtWw" and not parts[2].startswith("imptrack_pil_"):
            text_syms[parts[2]] = int(parts[0], 16) & ~1
    funcs = sorted((v, k) for k, v in text_syms.items())
    starts = [f[0] for f in funcs]
    import bisect

    def owner(pc):
        i = bisect.bisect_right(starts, pc) - 1
        return funcs[i][1] if i >= 0 else "?"

    worst_step, worst_breakdown, breakdown = -1, {}, {}
    worst_bus, worst_bus_breakdown, bus_breakdown = -1, {}, {}

    def bus_running_k(k):
        return k < len(bus_running) and bus_running[k]
    proc = subprocess.Popen(qemu_cmd(a.machine, elf, ["-singlestep", "-d", "exec,nochain"]),
                            cwd=wdir, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pc_re = re.compile(r"^Trace \d+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/")
    steps, cycles, buses = [], [], []
    in_bus, n_bus = False, 0
    in_cycle = in_step = False
    step_done = False
    n_step = n_cycle = 0
    total = 0
    for line in proc.stderr:
        m = pc_re.match(line)
        if not m:
            continue
        total += 1
        pc = int(m.group(1), 16)
        if in_bus:
            if pc in bus_ret:
                buses.append(n_bus)
                if bus_running_k(len(buses) - 1) and n_bus > worst_bus:
                    worst_bus, worst_bus_breakdown = n_bus, bus_breakdown
                in_bus = False
            else:
                n_bus += 1
                o = owner(pc)
                bus_breakdown[o] = bus_breakdown.get(o, 0) + 1
            continue
        if pc == bus_entry:
            in_bus, n_bus, bus_breakdown = True, 1, {}
            continue
        if in_crc:
            if pc in crc_ret:
                crc_counts.append(n_crc)
                in_crc = False
            else:
                n_crc += 1
            continue
        if crc_entry is not None and pc == crc_entry:
            in_crc, n_crc = True, 1
            continue
        if not in_cycle and pc == cycle_entry:
            in_cycle, n_cycle, step_done = True, 0, False
        if in_cycle:
            if pc in cycle_ret:
                cycles.append(n_cycle)
                in_cycle = False
                continue
            n_cycle += 1
            if not in_step and not step_done and pc == step_begin:
                in_step, n_step, breakdown = True, 0, {}
            if in_step and pc == step_end:
                steps.append(n_step)
                if n_step > worst_step:
                    worst_step, worst_breakdown = n_step, breakdown
                in_step, step_done = False, True
            if in_step:
                n_step += 1
                o = owner(pc)
                breakdown[o] = breakdown.get(o, 0) + 1
    proc.wait(timeout=600)
    console = proc.stdout.read().strip()
    if proc.returncode != 0 or len(steps) != a.steps or len(cycles) != a.steps \
            or len(buses) != a.steps:
        sys.exit(f"pil.py: trace run failed (exit {proc.returncode}, {len(steps)} steps, "
                 f"{len(cycles)} cycles, console: {console})")

    def stats(values):
        if not values:
            return None
        return {"min": min(values), "max": max(values),
                "mean": round(sum(values) / len(values), 1), "samples": len(values)}

    enabled = [k for k in range(a.steps) if statuses[k] & 4]
    linear = [k for k in enabled if not statuses[k] & 1]
    saturated = [k for k in enabled if statuses[k] & 1]
    disabled = [k for k in range(a.steps) if not statuses[k] & 4]
    plain = [k for k in range(a.steps) if flags[k] == 0]
    result = {
        "target": a.target, "machine": a.machine, "cpu": MACHINE_CPU.get(a.machine),
        "policy": POLICY, "scalar": scalar_kind(a.target),
        "method": "qemu-system-arm 7.2 TCG -singlestep -d exec,nochain: one log line per executed "
                  "guest instruction; counted between the imptrack_pil_step_begin/_end labels "
                  "(step) and from control_cycle() entry to its return (cycle)",
        "steps": a.steps,
        "step": {
            "enabled": stats([steps[k] for k in enabled]),
            "enabled_linear": stats([steps[k] for k in linear]),
            "enabled_saturated": stats([steps[k] for k in saturated]),
            "disabled": stats([steps[k] for k in disabled]),
        },
        "pil_cycle": {
            "no_supervisor_event": stats([cycles[k] for k in plain if statuses[k] & 4]),
            "with_supervisor_event": stats([cycles[k] for k in range(a.steps) if flags[k]]),
            "all": stats(cycles),
        },
        "full_cycle": stats([buses[k] for k in range(a.steps) if bus_running[k]]),
        "full_cycle_all": stats(buses),
        "crc8_frame": stats(crc_counts),
        "full_cycle_note": "bus_cycle(): app::Node::drain() (lockstep) receives REFERENCE and "
                           "SENSOR from the port, app::Axis::on_frame each, COMMAND sent to the port = "
                           "2x decode (length, CRC-8) + E2E receiver check + plausibility + "
                           "supervision + conversion + step + conversion + encode COMMAND "
                           "(CRC-8); 'full_cycle' is over cycles whose COMMAND says running",
        "worst_step_by_function": demangle(worst_breakdown),
        "worst_full_cycle_by_function": demangle(worst_bus_breakdown),
        "trace_instructions_total": total,
    }
    with open(os.path.join(wdir, "count.json"), "w") as f:
        json.dump(result, f, indent=2)
    print(json.dumps(result["step"], indent=1))
    print(json.dumps(result["pil_cycle"], indent=1))
    print("full cycle:", json.dumps(result["full_cycle"]), "crc per frame:",
          json.dumps(result["crc8_frame"]))
    return 0


FORBIDDEN = [
    (r"^(malloc|free|calloc|realloc|memalign|_malloc_r|_free_r|_calloc_r|_realloc_r|_sbrk|_sbrk_r|"
     r"__malloc_av_|__malloc_lock|_mallinfo_r)$", "heap"),
    (r"^_Zn[wa]|^_Zd[la]", "operator new/delete"),
    (r"^(__cxa_allocate_exception|__cxa_throw|__cxa_begin_catch|__cxa_end_catch|__cxa_rethrow|"
     r"__gxx_personality_v0|_Unwind_\w+|__cxa_atexit|atexit|__aeabi_unwind_cpp_pr\d|"
     r"__cxa_guard_acquire|__cxa_pure_virtual|_ZTI\w*|_ZTS\w*)$", "exceptions / RTTI / atexit"),
    (r"^(printf|iprintf|fprintf|sprintf|snprintf|vprintf|vfprintf|vsnprintf|_vfprintf_r|"
     r"_svfprintf_r|puts|fputs|putchar|fputc|fwrite|fread|fopen|fflush|_write|_read|_impure_ptr|"
     r"__sinit|_global_impure_ptr|__sfp)$", "stdio"),
    (r"^imptrack_firmware_rule_violated_", "link-rule marker"),
]


def cmd_symbols(a):
    elf = elf_path(a.source, a.target)
    table = symbols(elf)
    bad = []
    for name, kind in table.items():
        for pattern, rule in FORBIDDEN:
            if re.search(pattern, name):
                bad.append(f"{name} ({kind}, {rule})")
    undefined = [n for n, k in table.items() if k in ("U", "w", "v")]
    print(f"{elf}: {len(table)} symbols, undefined/weak-undefined: {undefined or 'none'}")
    if bad:
        print("forbidden symbols present:\n  " + "\n  ".join(bad))
        return 1
    if not any(n == "g_vector_table" for n in table) or "Reset_Handler" not in table:
        print("vector table or Reset_Handler missing")
        return 1
    print("no heap, new/delete, exception, RTTI or stdio symbols")
    return 0


PROBES = {
    "malloc": "imptrack_firmware_rule_violated_heap_malloc",
    "new": "imptrack_firmware_rule_violated_heap_operator_new",
    "printf": "imptrack_firmware_rule_violated_stdio_printf",
    "sbrk": "imptrack_firmware_rule_violated_heap_sbrk",
    "exceptions": "imptrack_firmware_rule_violated_exceptions_",
}


def cmd_probes(a):
    bdir = build_dir(a.source, a.target)
    failures = 0
    for probe, marker in PROBES.items():
        r = run(["cmake", "--build", bdir, "--target", f"probe_{probe}"])
        out = r.stdout + r.stderr
        if r.returncode == 0:
            print(f"probe_{probe}: LINKED, but it uses a forbidden facility")
            failures += 1
        elif marker not in out:
            print(f"probe_{probe}: failed, but not with the link-rule marker {marker}:\n{out[-3000:]}")
            failures += 1
        else:
            line = next((l for l in out.splitlines() if marker in l), "")
            print(f"probe_{probe}: link refused as expected: {line.strip()[-160:]}")
    return 1 if failures else 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("command", choices=["build", "compare", "count", "symbols", "probes"])
    p.add_argument("--source", required=True)
    p.add_argument("--target", required=True, choices=sorted(TARGET_SCALAR))
    p.add_argument("--machine", choices=sorted(MACHINE_CPU))
    p.add_argument("--host-tool")
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--elf", help="measure this image instead of the preset's (experiments)")
    p.add_argument("--policy", choices=["exact", "short"], default="exact",
                   help="fixed-point image: exact (Fixed x Fixed, the reference) or short "
                        "(ShortCoef, cortex-m0plus only); results in build/<T>/pil-short/<M>/")
    a = p.parse_args()
    global ELF_OVERRIDE, POLICY
    POLICY = a.policy
    if POLICY == "short" and a.target != "cortex-m0plus":
        p.error("--policy short exists for --target cortex-m0plus only")
    ELF_OVERRIDE = os.path.abspath(a.elf) if a.elf else None
    a.source = os.path.abspath(a.source)
    if a.command in ("compare", "count") and (not a.machine or not a.host_tool):
        p.error("compare and count need --machine and --host-tool")
    return {"build": cmd_build, "compare": cmd_compare, "count": cmd_count,
            "symbols": cmd_symbols, "probes": cmd_probes}[a.command](a)


if __name__ == "__main__":
    sys.exit(main())
