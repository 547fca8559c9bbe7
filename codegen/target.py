"""Embedded targets, measured where they run: the generated C and the C API cross-compiled for an ARM
Cortex-M core with ``ziglang`` (clang with musl's libm for thumb targets) and run in the ``unicorn``
CPU emulator (both pip packages: the optional extra ``embedded``).

:func:`measure_target` builds ``vscmg_harness.c`` (the scenario baked into the generated header,
integrated with the C API) for a :class:`Target` and reports

* flash: ``.text`` + ``.rodata`` of the model's and the API's objects, and of the whole linked image
  (with musl's libm and compiler-rt, what a firmware would hold);
* the stack of one ``vscmg_api_step`` call: measured in the emulator, from the stack pointer at its
  entry to the lowest byte written below it (libm included), on a stack filled with a pattern;
* instructions per RK4 step: instructions the emulated core executes in one ``vscmg_api_step``,
  counted at five steps spread over the run (a step's work depends on the state), their mean and
  maximum, and the microseconds at the part's clock (one instruction per cycle: an estimate);
* soft-float double calls: entries into compiler-rt's double helpers (``__aeabi_d*`` and the like)
  over the whole run, per step, by calling function (a float build's own code must make none; libm's
  float sine and cosine may);
* the scenario's final state on the target, against the host's build of the same code (gcc) in the
  same precision and in double.

Every target compiles with ``-std=c99 -ffp-contract=off`` (no fused multiply-adds: the operations of
the symbolic model), the float builds also with ``-Wdouble-promotion -Werror``, and a float build's
objects must not call a soft-float double helper (checked in their symbol tables).
"""

from __future__ import annotations

import importlib.util
import shutil
import struct
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .build import find_compiler, run_compiler, text_size
from .functions import C_DIR

HARNESS = "vscmg_harness.c"
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off")
FLOAT_STRICT = ("-Wdouble-promotion",)


class TargetUnavailable(RuntimeError):
    """The cross-compiler or the emulator is not installed (``pip install 'vscmg[embedded]'``)."""


@dataclass(frozen=True)
class Target:
    """A core to build for: its compiler target and CPU with FPU features, its emulator model."""

    name: str
    triple: str | None  # zig's target; None: the host's own compiler
    cpu: str | None  # zig's -mcpu, with the FPU's features
    uc_cpu: str | None  # unicorn's CPU model constant (arm_const)
    precision: str  # what the FPU does in hardware: "float" or "double"
    clock_mhz: float | None  # a typical part's clock, for the time estimate
    part: str

    @property
    def emulated(self) -> bool:
        return self.uc_cpu is not None


TARGETS = {
    "cortex-m4f": Target("cortex-m4f", "thumb-linux-musleabihf", "cortex_m4+vfp4d16sp", "UC_CPU_ARM_CORTEX_M4",
                         "float", 168.0, "Cortex-M4F at 168 MHz (STM32F407)"),
    "cortex-m7": Target("cortex-m7", "thumb-linux-musleabihf", "cortex_m7+fp_armv8d16", "UC_CPU_ARM_CORTEX_M7",
                        "double", 480.0, "Cortex-M7 at 480 MHz (STM32H743)"),
    "host": Target("host", None, None, None, "double", None, "this machine (gcc)"),
}
"""The targets of ``vscmg codegen --target``. The M4F's FPU is single precision (FPv4-SP-D16), the
M7's double (FPv5-D16). musl is built for each by ziglang on first use (a few minutes, cached by zig)."""

SOFT_DOUBLE = ("__aeabi_d", "__adddf3", "__subdf3", "__muldf3", "__divdf3", "__extendsfdf2", "__truncdfsf2",
               "__aeabi_f2d", "__aeabi_d2f", "__eqdf2", "__nedf2", "__ltdf2", "__ledf2", "__gtdf2", "__gedf2",
               "__unorddf2", "__fixdfsi", "__floatsidf")


def is_soft_double(symbol: str) -> bool:
    """A compiler-rt helper doing double arithmetic in software."""
    base = symbol.rsplit(".", 1)[-1]
    return any(base.startswith(p) for p in SOFT_DOUBLE)


def available() -> bool:
    return importlib.util.find_spec("ziglang") is not None and importlib.util.find_spec("unicorn") is not None


def _zig_cc() -> list[str]:
    if importlib.util.find_spec("ziglang") is None:
        raise TargetUnavailable("the ARM targets need ziglang and unicorn: pip install 'vscmg[embedded]'")
    return [sys.executable, "-m", "ziglang", "cc"]


# --------------------------------------------------------------------------------------------------
# ELF32 (little-endian): sections, symbols, loadable segments

@dataclass(frozen=True)
class Elf:
    sections: dict[str, tuple[int, int, int]]  # name -> (type, address, size)
    symbols: dict[str, tuple[int, int, int, int]]  # name -> (value, size, type, section index)
    segments: list[tuple[int, bytes, int]]  # (address, file bytes, size in memory)


def read_elf(path: Path) -> Elf:
    b = Path(path).read_bytes()
    if b[:4] != b"\x7fELF" or b[4] != 1 or b[5] != 1:
        raise ValueError(f"{path}: not a little-endian ELF32 file")
    phoff, shoff = struct.unpack_from("<II", b, 28)
    phentsize, phnum, shentsize, shnum, shstrndx = struct.unpack_from("<HHHHH", b, 42)
    segments = []
    for i in range(phnum):
        p_type, p_off, p_vaddr, _, p_filesz, p_memsz, _, _ = struct.unpack_from("<8I", b, phoff + i * phentsize)
        if p_type == 1:  # PT_LOAD
            segments.append((p_vaddr, b[p_off:p_off + p_filesz], p_memsz))
    secs = [struct.unpack_from("<10I", b, shoff + i * shentsize) for i in range(shnum)]

    def name(off: int, tab) -> str:
        start = tab[4] + off
        return b[start:b.index(b"\0", start)].decode()

    sections = {name(s[0], secs[shstrndx]): (s[1], s[3], s[5]) for s in secs} if shnum else {}
    symbols = {}
    for s in secs:
        if s[1] == 2:  # SHT_SYMTAB
            strtab = secs[s[6]]
            for k in range(s[5] // 16):
                st_name, value, size, info, _, shndx = struct.unpack_from("<IIIBBH", b, s[4] + 16 * k)
                if st_name:
                    symbols[name(st_name, strtab)] = (value, size, info & 0xF, shndx)
    return Elf(sections, symbols, segments)


def flash_bytes(elf: Elf) -> dict[str, int]:
    """.text and .rodata (all their subsections) of an object or image."""
    out = {"text": 0, "rodata": 0}
    for n, (kind, _, size) in elf.sections.items():
        if kind == 8:  # NOBITS
            continue
        for k in out:
            if n == f".{k}" or n.startswith(f".{k}."):
                out[k] += size
    return out


# --------------------------------------------------------------------------------------------------
# Building

def _flags(target: Target, real: str) -> list[str]:
    flags = [*STRICT, "-O2"]
    if real == "float":
        flags += FLOAT_STRICT
    if target.triple is not None:
        flags = ["-target", target.triple, f"-mcpu={target.cpu}", *flags]
    return flags


def _compiler(target: Target) -> list[str]:
    if target.triple is not None:
        return _zig_cc()
    cc = find_compiler()
    if cc is None:
        raise TargetUnavailable("no host C compiler (set CC or install gcc)")
    return [cc]


def _toolchain_for(gen_dir: Path, name: str, target: Target) -> tuple[Path, str, list[str], list[str], list[str]]:
    """(the generated folder, its real type, the compiler, its flags, the harness's defines) of a build of
    the generated C for ``target``."""
    gen_dir = Path(gen_dir).resolve()
    header = (gen_dir / f"{name}.h").read_text()
    real = "float" if "#define casadi_real float" in header else "double"
    flags = _flags(target, real)
    defs = [f"-DMODEL={name}", f"-DMODEL_UC={name.upper()}", f"-DVSCMG_API_REAL={real}", f"-I{gen_dir}"]
    return gen_dir, real, _compiler(target), flags, defs


def build(gen_dir: Path, name: str, target: Target, work: Path) -> dict:
    """Compile the generated folder's model and API (objects, for their sizes) and link the harness
    (an ELF for an ARM target, a host program otherwise) in ``work``."""
    gen_dir, real, cc, flags, defs = _toolchain_for(gen_dir, name, target)
    shutil.copy(C_DIR / HARNESS, work / HARNESS)
    objs = {}
    for stem, extra in ((name, ["-Wno-unused-parameter"]), ("vscmg_api", [])):
        obj = work / f"{stem}.o"
        run_compiler([*cc, *flags, *extra, *defs, "-c", str(gen_dir / f"{stem}.c"), "-o", str(obj)], work)
        objs[stem] = obj
    harness_flags = [*flags, *defs] + ([] if target.emulated else ["-DVSCMG_HARNESS_PRINT"])
    if target.emulated:
        image = work / "harness.elf"
        run_compiler([*cc, *harness_flags, "-static", HARNESS, *(str(o) for o in objs.values()), "-o", str(image),
                      "-lm"], work)
    else:
        image = work / "harness"
        run_compiler([*cc, *harness_flags, HARNESS, *(str(o) for o in objs.values()), "-o", str(image), "-lm"], work)
    return {"real": real, "flags": flags, "objects": objs, "image": image}


# --------------------------------------------------------------------------------------------------
# Running in the emulator

class Emulator:
    """A linked harness image in unicorn's model of the target's core."""

    STACK, STACK_SIZE, RETURN = 0x20000000, 0x80000, 0x30000000
    FILL = 0xA5

    def __init__(self, image: Path, target: Target):
        import unicorn
        from unicorn import arm_const

        self._uc_mod, self._arm = unicorn, arm_const
        self.elf = read_elf(image)
        # the Cortex-M model is chosen with ctl_set_cpu_model (with UC_MODE_MCLASS unicorn keeps its M33)
        uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB)
        uc.ctl_set_cpu_model(getattr(arm_const, target.uc_cpu))
        page = 0x1000
        ranges = sorted(((a & ~(page - 1)), (a + m + page - 1) & ~(page - 1)) for a, _, m in self.elf.segments)
        merged: list[list[int]] = []
        for lo, hi in ranges:  # segments may share a page
            if merged and lo <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        for lo, hi in merged:
            uc.mem_map(lo, hi - lo)
        for addr, data, _ in self.elf.segments:
            uc.mem_write(addr, data)
        uc.mem_map(self.STACK, self.STACK_SIZE)
        uc.mem_map(self.RETURN, page)
        uc.mem_write(self.RETURN, b"\xfe\xe7")  # b . (never reached: the run stops at this address)
        self.uc = uc

    def symbol(self, name: str) -> int:
        return self.elf.symbols[name][0] & ~1

    def call(self, function: str, *args: int, count: bool = False, watch: tuple[str, ...] = (),
             count_blocks: bool = False) -> dict:
        """Call ``function`` (Thumb, integer arguments in r0-r3) on a freshly filled stack; returns r0,
        the instructions executed (``count``: a hook on every instruction; ``count_blocks``: a hook on
        every translated block, which adds the block's instructions, :meth:`block_instructions`: the
        same count, far faster for long calls), the calls of each function entry in ``watch``, the
        stack pointer at the first entry of each watched function and the lowest stack byte written."""
        uc, arm = self.uc, self._arm
        unicorn = self._uc_mod
        uc.mem_write(self.STACK, bytes([self.FILL]) * self.STACK_SIZE)
        uc.reg_write(arm.UC_ARM_REG_SP, self.STACK + self.STACK_SIZE)
        uc.reg_write(arm.UC_ARM_REG_LR, self.RETURN | 1)
        for reg, a in zip((arm.UC_ARM_REG_R0, arm.UC_ARM_REG_R1, arm.UC_ARM_REG_R2, arm.UC_ARM_REG_R3), args):
            uc.reg_write(reg, a)
        n, nb = [0], [0]
        calls = {w: 0 for w in watch}
        callers: dict[tuple[str, int], int] = {}  # (watched function, return address) -> entries
        sp_at = {}
        hooks = []
        if count:
            def every(_uc, _addr, _size, _ud):
                n[0] += 1
            hooks.append(uc.hook_add(unicorn.UC_HOOK_CODE, every))
        if count_blocks:
            sizes: dict[tuple[int, int], int] = {}

            def block(_uc, addr, size, _ud):
                key = (addr, size)
                if key not in sizes:
                    sizes[key] = self.block_instructions(bytes(_uc.mem_read(addr, size)))
                nb[0] += sizes[key]
            hooks.append(uc.hook_add(unicorn.UC_HOOK_BLOCK, block))
        def entry_of(name: str):
            def entry(_uc, _addr, _size, _ud):
                calls[name] += 1
                key = (name, _uc.reg_read(arm.UC_ARM_REG_LR) & ~1)
                callers[key] = callers.get(key, 0) + 1
                sp_at.setdefault(name, _uc.reg_read(arm.UC_ARM_REG_SP))
            return entry

        for w in watch:
            addr = self.symbol(w)
            hooks.append(uc.hook_add(unicorn.UC_HOOK_CODE, entry_of(w), begin=addr, end=addr))
        # code translated before a hook was added would not call it: translate afresh (and again after)
        uc.ctl_flush_tb()
        try:
            uc.emu_start(self.symbol(function) | 1, self.RETURN)
        finally:
            for h in hooks:
                uc.hook_del(h)
            uc.ctl_flush_tb()
        stack = bytes(uc.mem_read(self.STACK, self.STACK_SIZE))
        lowest = next((i for i, v in enumerate(stack) if v != self.FILL), self.STACK_SIZE)
        return {"r0": uc.reg_read(arm.UC_ARM_REG_R0), "instructions": n[0] if count else nb[0],
                "instructions_by_block": nb[0], "calls": calls, "sp_at": sp_at,
                "lowest": self.STACK + lowest, "callers": callers}

    @staticmethod
    def block_instructions(code: bytes) -> int:
        """Thumb-2 instructions in a block of code: a halfword whose top five bits are 11101, 11110 or
        11111 starts a 32-bit instruction, any other a 16-bit one."""
        i, n = 0, 0
        while i + 1 < len(code):
            hw = code[i] | (code[i + 1] << 8)
            i += 4 if (hw >> 11) in (0b11101, 0b11110, 0b11111) else 2
            n += 1
        return n

    def function_at(self, addr: int) -> str | None:
        """The function (FUNC symbol) whose code holds ``addr``."""
        for name, (value, size, kind, _) in self.elf.symbols.items():
            start = value & ~1
            if kind == 2 and start <= addr < start + max(size, 1):
                return name
        return None

    def read(self, symbol: str, n: int, real: str) -> np.ndarray:
        size = 4 if real == "float" else 8
        raw = bytes(self.uc.mem_read(self.symbol(symbol), n * size))
        return np.array(struct.unpack(f"<{n}{'f' if real == 'float' else 'd'}", raw), dtype=float)


def _run_sampled(emu: "Emulator", steps: int, watch: tuple[str, ...]) -> dict:
    """The scenario's ``steps`` steps in the emulator, the soft-float helpers' entries counted throughout
    and, at five steps spread over the run (the first, the quarters, the last), the instructions and the
    stack of that one step (the work of a step depends on the state: libm's range reduction, the
    command conditioning's branches)."""
    def check(r: dict) -> dict:
        if _signed(r["r0"]) != 0:
            raise RuntimeError(f"the harness failed in the emulator (code {_signed(r['r0'])})")
        return r

    check(emu.call("harness_init"))
    at = sorted({0, steps // 4, steps // 2, (3 * steps) // 4, steps - 1} - {-1}) if steps > 0 else []
    done, instr, stack = 0, [], 0
    by_function: dict[str, int] = {}

    def add(r: dict) -> None:
        for (callee, lr), c in r["callers"].items():
            if callee in watch:
                f = emu.function_at(lr) or "?"
                by_function[f] = by_function.get(f, 0) + c

    for k in at:
        if k > done:
            add(check(emu.call("harness_steps", k - done, watch=watch)))
        r = check(emu.call("harness_steps", 1, count=True, watch=watch + ("vscmg_api_step",)))
        add(r)
        instr.append(r["instructions"])
        stack = max(stack, r["sp_at"]["vscmg_api_step"] - r["lowest"])
        done = k + 1
    if steps > done:
        add(check(emu.call("harness_steps", steps - done, watch=watch)))
    return {"at": [k + 1 for k in at], "instructions": instr, "stack": stack, "soft_callers": by_function}


def _signed(r0: int) -> int:
    return r0 - (1 << 32) if r0 & 0x80000000 else r0


def host_final_state(gen_dir: Path, name: str, work: Path) -> np.ndarray:
    """The scenario's final state from the host build of the same generated folder."""
    b = build(gen_dir, name, TARGETS["host"], work)
    out = run_compiler([str(b["image"])], work)
    return np.array([float(v) for v in out.split()])


def measure_target(gen_dir, name: str, target: Target, groups: dict[str, slice], steps: int,
                   reference_dir: Path | None = None) -> dict:
    """Build the harness of a generated folder (with a scenario) for ``target`` and measure it (see the
    module's docstring). ``reference_dir``: a double-precision generation of the same model, for the
    comparison of a float build against double on the host. ``groups``: the state's groups (name ->
    slice), for the comparisons, each group's error relative to its norm."""
    nx = max(g.stop for g in groups.values())
    gen_dir = Path(gen_dir)
    with tempfile.TemporaryDirectory(prefix="vscmg-target-") as tmp:
        work = Path(tmp)
        (work / "t").mkdir()
        b = build(gen_dir, name, target, work / "t")
        objs = {k: read_elf(o) if target.emulated else None for k, o in b["objects"].items()}
        out: dict = {"target": target.name, "part": target.part, "precision": b["real"],
                     "flags": b["flags"], "steps": steps}
        if target.emulated:
            sizes = {k: flash_bytes(e) for k, e in objs.items()}
            out["flash_bytes"] = {"model": sum(sizes[name].values()), "api": sum(sizes["vscmg_api"].values()),
                                  "image": sum(flash_bytes(read_elf(b["image"])).values())}
            out["flash_detail"] = sizes
            soft = sorted({s for e in objs.values() for s, (_, _, _, shndx) in e.symbols.items()
                           if shndx == 0 and is_soft_double(s)})
            out["soft_double_symbols_in_objects"] = soft
            emu = Emulator(b["image"], target)
            helpers = tuple(sorted(s for s, v in emu.elf.symbols.items() if is_soft_double(s) and v[2] == 2))
            by_addr: dict[int, str] = {}  # helpers share code under several names: each address once
            for h in helpers:
                by_addr.setdefault(emu.symbol(h), h)
            watch = tuple(by_addr.values())
            steps_run = _run_sampled(emu, steps, watch)
            out["instructions_per_step"] = int(round(np.mean(steps_run["instructions"])))
            out["instructions_per_step_max"] = int(max(steps_run["instructions"]))
            out["instructions_sampled_at_steps"] = steps_run["at"]
            out["us_per_step_at_clock"] = out["instructions_per_step"] / target.clock_mhz
            out["clock_mhz"] = target.clock_mhz
            # who calls the helpers: the generated code and the API (must be nobody in a float build), or libm
            own = {n for e in objs.values() for n, (_, _, kind, shndx) in e.symbols.items() if kind == 2 and shndx}
            callers = steps_run["soft_callers"]
            out["soft_double_calls_per_step"] = sum(callers.values()) / steps
            out["soft_double_calls_per_step_from_own_code"] = sum(c for f, c in callers.items() if f in own) / steps
            out["soft_double_callers"] = dict(sorted(callers.items(), key=lambda kv: -kv[1]))
            out["stack_step_bytes"] = steps_run["stack"]
            x = emu.read("harness_x", nx, b["real"])
        else:
            sizes = {k: text_size(o, ("text", "rodata")) for k, o in b["objects"].items()}
            out["flash_bytes"] = {"model": sizes[name], "api": sizes["vscmg_api"], "image": None}
            x = np.array([float(v) for v in run_compiler([str(b["image"])], work / "t").split()])
        (work / "h").mkdir()
        host = host_final_state(gen_dir, name, work / "h")
        out["final_state"] = x.tolist()
        out["host_final_state"] = host.tolist()
        out["rel_diff_vs_host"] = _rel_by_group(x, host, groups)
        if reference_dir is not None:
            (work / "d").mkdir()
            ref = host_final_state(Path(reference_dir), name, work / "d")
            out["rel_diff_vs_host_double"] = _rel_by_group(x, ref, groups)
    return out


def _rel_by_group(x: np.ndarray, ref: np.ndarray, groups: dict[str, slice]) -> dict[str, float]:
    """|x_g - ref_g| / |ref_g| for each group g of the state (absolute where ref_g is 0)."""
    out = {}
    for g, sl in groups.items():
        den = float(np.linalg.norm(ref[sl]))
        err = float(np.linalg.norm(x[sl] - ref[sl]))
        out[g] = err / den if den > 0 else err
    return out


# --------------------------------------------------------------------------------------------------
# The onboard MPC (a scenario with an [mpc] table: <name>_mpc.c and vscmg_api_mpc.c)

MPC_HARNESS = "vscmg_harness_mpc.c"
MPC_CALLS = 3
"""MPC calls measured in the emulator (each after the period's plant steps of the one before)."""
POINTER_BYTES = 4  # the Cortex-M's


def _header_int(header: str, macro: str) -> int:
    import re

    m = re.search(rf"^#define {macro} (\d+)", header, re.MULTILINE)
    if m is None:
        raise ValueError(f"the generated header defines no {macro}")
    return int(m.group(1))


def build_mpc(gen_dir: Path, name: str, target: Target, work: Path) -> dict:
    """Compile the generated folder's model, MPC and both APIs (objects, for their sizes) and link the
    MPC harness for an emulated ``target`` in ``work``."""
    if not target.emulated:
        raise TargetUnavailable(f"the MPC is measured on an emulated core, not on {target.name}")
    gen_dir, real, cc, flags, defs = _toolchain_for(gen_dir, name, target)
    shutil.copy(C_DIR / MPC_HARNESS, work / MPC_HARNESS)
    objs = {}
    for stem, extra in ((name, ["-Wno-unused-parameter"]), ("vscmg_api", []),
                        (f"{name}_mpc", ["-Wno-unused-parameter"]), ("vscmg_api_mpc", [])):
        obj = work / f"{stem}.o"
        run_compiler([*cc, *flags, *extra, *defs, "-c", str(gen_dir / f"{stem}.c"), "-o", str(obj)], work)
        objs[stem] = obj
    image = work / "harness_mpc.elf"
    run_compiler([*cc, *flags, *defs, "-static", MPC_HARNESS, *(str(o) for o in objs.values()), "-o", str(image),
                  "-lm"], work)
    return {"real": real, "flags": flags, "objects": objs, "image": image}


def measure_mpc_target(gen_dir, name: str, target: Target, step, warm_up, calls: int = MPC_CALLS,
                       count_each: bool = False, plan=None) -> dict:
    """The MPC of a generated folder on ``target`` (emulated): its flash, the static memory its plan and
    work take, and for ``calls`` calls of the closed loop (the plant between them), the instructions
    and the stack of each ``vscmg_api_mpc_step``, with the emulated results against the same
    Functions in CasADi's virtual machine (``step``, ``warm_up``: the Functions the C was generated
    from), each call from the state and plan the emulated one had. The instructions are counted per
    translated block (``count_each``: also per instruction, as the model's step is, ``instructions_each``
    of each call: the same number, tens of times slower).

    The harness starts the MPC as the generated code says (``first_plan``): from the ground plan it
    carries (``<NAME>_MPC_HAS_PLAN``; ``plan``, the :class:`vscmg.codegen.mpc.MpcPlan` it was generated
    with, is what the memory must then hold) or by the warm-up (``warm_up`` of the state it sampled);
    ``rel_diff_vs_casadi["first_plan"]``: the memory's plan after the start against that."""
    gen_dir = Path(gen_dir)
    h = (gen_dir / f"{name}_mpc.h").read_text()
    NAME = name.upper()
    nx, nu, N, ny = (_header_int(h, f"{NAME}_MPC_{k}") for k in ("NX", "NU", "N", "NY"))
    mem = _header_int(h, f"{NAME}_MPC_MEM")
    wk = {k: _header_int(h, f"{NAME}_MPC_WORK_{k}") for k in ("ARG", "RES", "IW", "W")}
    with tempfile.TemporaryDirectory(prefix="vscmg-target-mpc-") as tmp:
        b = build_mpc(gen_dir, name, target, Path(tmp))
        real = b["real"]
        size = 4 if real == "float" else 8
        sizes = {k: flash_bytes(read_elf(o)) for k, o in b["objects"].items()}
        emu = Emulator(b["image"], target)

        def check(r: dict, what: str) -> dict:
            if _signed(r["r0"]) != 0:
                raise RuntimeError(f"the MPC harness failed in the emulator at {what} (code {_signed(r['r0'])})")
            return r

        nX, nU, nY = nx * (N + 1), nu * N, ny * (N + 1)
        ground = struct.unpack("<i", bytes(emu.uc.mem_read(emu.symbol("harness_mpc_first_plan"), 4)))[0] == 1
        if ground != (f"#define {NAME}_MPC_HAS_PLAN 1" in h):
            raise RuntimeError("the MPC harness started otherwise than the generated header says")
        if ground and plan is None:
            raise ValueError("the generated MPC carries a ground plan: give measure_mpc_target the plan")
        first = "ground" if ground else "warm-up"
        check(emu.call("harness_mpc_init"), f"the start ({first})")
        x0 = emu.read("harness_mpc_x", nx, real)
        got = emu.read("harness_mpc_reals", nX + nU + nY, real)  # the memory's X, U, Y
        start = (np.concatenate([np.asarray(a, dtype=float).ravel(order="F") for a in (plan.X, plan.U, plan.Y)])
                 if ground else np.concatenate([np.array(v).ravel(order="F") for v in warm_up(x0)]))
        diffs = {"first_plan": _rel(got, start)}
        plan = got
        per_call, worst_u, worst_plan, status = [], 0.0, 0.0, []
        for k in range(calls):
            X_in = plan[:nX].reshape((nx, N + 1), order="F")
            U_in = plan[nX:nX + nU].reshape((nu, N), order="F")
            Y_in = plan[nX + nU:].reshape((ny, N + 1), order="F")
            r = check(emu.call("harness_mpc_call", count_blocks=True, count=count_each,
                                watch=("vscmg_api_mpc_step",)), f"call {k}")
            x = emu.read("harness_mpc_x", nx, real)
            u = emu.read("harness_mpc_u", nu, real)
            info = emu.read("harness_mpc_info", 6, real)
            plan = emu.read("harness_mpc_reals", nX + nU + nY, real)
            out = [np.array(v) for v in step(x, X_in, U_in, float(k), Y_in)]
            worst_u = max(worst_u, _rel(u, out[0].ravel()))
            worst_plan = max(worst_plan, _rel(plan, np.concatenate([out[i].ravel(order="F") for i in (1, 2, 10)])))
            status.append(int(info[0]))
            per_call.append({"instructions": r["instructions_by_block"],
                             **({"instructions_each": r["instructions"]} if count_each else {}),
                             "stack_bytes": r["sp_at"]["vscmg_api_mpc_step"] - r["lowest"],
                             "status": int(info[0]), "status_casadi": int(round(out[3].item())),
                             "mu": float(info[1]), "cost": float(info[3])})
            if k < calls - 1:
                check(emu.call("harness_mpc_hold"), f"the plant after call {k}")
        diffs.update(u=worst_u, plan=worst_plan)
        instr = [c["instructions"] for c in per_call]
        typical = instr[1:] if len(instr) > 1 else instr
        ram = (mem + wk["W"]) * size + wk["IW"] * 8 + (wk["ARG"] + wk["RES"]) * POINTER_BYTES
        return {
            "target": target.name, "part": target.part, "precision": real, "flags": b["flags"],
            "sizes": {"nx": nx, "nu": nu, "N": N}, "first_plan": first,
            "flash_bytes": {"mpc": sum(sizes[f"{name}_mpc"].values()), "api": sum(sizes["vscmg_api_mpc"].values()),
                            "image": sum(flash_bytes(read_elf(b["image"])).values())},
            "flash_detail": {k: v for k, v in sizes.items() if k in (f"{name}_mpc", "vscmg_api_mpc")},
            "ram_bytes": {"plan": mem * size, "work": ram - mem * size, "total": ram},
            "calls": per_call,
            "instructions_first_call": instr[0],
            "instructions_per_call": int(round(np.mean(typical))),
            "instructions_per_call_max": int(max(instr)),
            "ms_per_call_at_clock": float(np.mean(typical)) / target.clock_mhz / 1000.0,
            "ms_first_call_at_clock": instr[0] / target.clock_mhz / 1000.0,
            "clock_mhz": target.clock_mhz,
            "stack_call_bytes": max(c["stack_bytes"] for c in per_call),
            "rel_diff_vs_casadi": diffs,
        }


def _rel(x: np.ndarray, ref: np.ndarray) -> float:
    """max |x - ref| / max |ref| (absolute where ref is 0)."""
    x, ref = np.asarray(x, dtype=float).ravel(), np.asarray(ref, dtype=float).ravel()
    den = float(np.abs(ref).max()) if ref.size else 0.0
    err = float(np.abs(x - ref).max()) if ref.size else 0.0
    return err / den if den > 0 else err
