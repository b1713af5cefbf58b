"""An exported law on a Cortex-M4F: cross-compiled, run under QEMU, its instructions counted.

``fxtquad export-c --target cortex-m4f`` (docs/export-c.md, "On a Cortex-M4F"):

* :func:`build` compiles the export with ``arm-none-eabi-gcc`` (Debian's
  ``gcc-arm-none-eabi`` with newlib-nano) for ``-mcpu=cortex-m4 -mfpu=fpv4-sp-d16
  -mfloat-abi=hard``, float or double, ``-O2`` or ``-Os``, into a bare-metal image for QEMU's
  ``mps2-an386`` (a Cortex-M4 with FPU): start-up code, vector table and linker script in
  ``codegen/templates/m4f``, and a harness that steps the law over inputs recorded from a
  real flight and writes its outputs back to the host over Arm semihosting;
* :func:`run_image` runs it under ``qemu-system-arm -d in_asm,exec,nochain`` with the log
  filtered (``-dfilter``) to the law and the library code it calls: every execution of a
  translation block is one log line, counted by the instructions QEMU disassembled for it (or,
  in mode ``insn``, ``-singlestep``: one instruction per block; the same counts). A step's count
  runs from one entry of ``NAME_step`` to the next. These are *instructions*, counted; a time on
  a real Cortex-M4 is an estimate from them (:func:`cycle_estimate`), never a measurement;
* :func:`measure` adds the sizes (``.text`` of the law's object, its static RAM and the
  caller's state struct), the worst stack (painted and read back on the target, beside the
  ``-fstack-usage`` bound), every double-precision routine in the image, and the outputs'
  error against the host's compiled law on the same inputs;
* :func:`closed_loop` flies the float build (the same C, compiled for the host) against the
  double kernel on the 100-s spiral and the benchmark's hover task; :func:`lockstep_spiral`
  flies the spiral through the emulator in lock-step (:class:`EmulatedController`).

Nothing here runs at import; without the tools every entry raises
:class:`~fxtquad.errors.InputError` naming what is missing (:func:`missing_tools`).
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..control.base import PythonController
from ..errors import InputError

#: The target: Crazyflie's STM32F405 is this core (Cortex-M4, single-precision FPU, 168 MHz).
M4_FLAGS = ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb")
#: QEMU's machine: Arm's MPS2 with the AN386 FPGA image, a Cortex-M4 with FPU (4 MiB code RAM at 0).
MACHINE = "mps2-an386"
#: The four builds of ``embedded.json``, in order: precision, optimisation.
BUILDS = ("float-O2", "float-Os", "double-O2", "double-Os")
#: Clock of the Crazyflie's STM32F405 [Hz], for time estimates only.
CLOCK_HZ = 168e6
#: Cortex-M4 FPU cycle costs (Arm Cortex-M4 Technical Reference Manual, table 7-1): VDIV.F32
#: and VSQRT.F32 take 14 cycles; VADD/VSUB/VMUL.F32 1 (VMLA/VFMA 3). Every other
#: instruction takes at least 1: an estimate from counts is a lower bound.
DIV_SQRT_CYCLES = 14
#: Debian packages that provide the tools (``.ci/run`` installs them).
PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
#: Recorded steps per flight (evenly spaced, first and last included); the double builds (soft
#: floating point, ~100,000 instructions a step) run every DOUBLE_EVERY-th of them.
STEPS = 250
DOUBLE_EVERY = 25
#: Harness file names (the linker script places them before the law: ``link.ld``).
_MAIN, _STARTUP = "fq_m4f_main", "startup"
_TOOLS = {"gcc": "arm-none-eabi-gcc", "nm": "arm-none-eabi-nm", "objdump": "arm-none-eabi-objdump",
          "size": "arm-none-eabi-size", "qemu": "qemu-system-arm"}
#: C99 <math.h> functions in double precision: any of them (or its fdlibm internals
#: ``__ieee754_NAME``/``__kernel_NAME``) in a float image is a double-precision call.
_DOUBLE_MATH = ("acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp ldexp log "
                "log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil floor "
                "nearbyint rint lrint llrint round lround llround trunc fmod remainder remquo copysign nan nextafter "
                "fdim fmax fmin fma rem_pio2 sincos").split()
_DOUBLE_RE = re.compile(r"^(?:__aeabi_(?:d\w+|[iu]?l?2d|f2d)|__\w*df\d?|__\w*df[a-z]+\d?|"
                        r"(?:__ieee754_|__kernel_)?(?:" + "|".join(_DOUBLE_MATH) + r"))$")


def missing_tools() -> str | None:
    """Why the Cortex-M4F pipeline cannot run here (None: it can).

    Returns
    -------
    str or None
        e.g. ``"arm-none-eabi-gcc, qemu-system-arm not found (Debian: apt-get install ...)"``.
    """
    gone = [exe for exe in _TOOLS.values() if shutil.which(exe) is None]
    if not gone:
        return None
    return f"{', '.join(gone)} not found (Debian: apt-get install {PACKAGES})"


def tools() -> dict:
    """Absolute paths of the cross tools and QEMU.

    Raises
    ------
    InputError
        One is missing (:func:`missing_tools`).
    """
    why = missing_tools()
    if why:
        raise InputError(f"--target cortex-m4f: {why}")
    return {k: shutil.which(exe) for k, exe in _TOOLS.items()}


def is_double_routine(symbol: str) -> bool:
    """Whether a symbol of an image is a double-precision routine.

    libgcc's soft-float double arithmetic (``__aeabi_dmul``, ``__aeabi_f2d``, ``__muldf3``,
    ``__extendsfdf2``...) and libm's double functions with their fdlibm internals (``sin``,
    ``__ieee754_sqrt``, ``__kernel_rem_pio2``...); their ``f`` twins (``sinf``, ``__ieee754_sqrtf``)
    are not.
    """
    return bool(_DOUBLE_RE.match(symbol))


def exportable_controllers() -> list[str]:
    """Every registered controller that can be exported (a compiled kernel), in registry order.

    Read from the registry, so a controller registered later (a plugin, a new built-in) is
    covered without a list to update.
    """
    from ..control import REGISTRY, make_controller
    from ..control.base import KernelController

    return [name for name in REGISTRY if isinstance(make_controller(name), KernelController)]


# --- inputs ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Recording:
    """What the law read at some steps of a real flight, and what the host's compiled law gave.

    Attributes
    ----------
    source : str
        The flight (scenario and controller), for the report.
    t : (n,) ndarray
        Times [s].
    x : (n, nx) ndarray
        Plant states (eq. 7 order) and the measurements the law reads.
    xc : (n, nc) ndarray
        Recorded controller states (each step is evaluated on its own: an open-loop replay).
    r : (n, 18) ndarray
        References.
    host : (n, 6 + nc) ndarray
        The simulator's compiled kernel on the same inputs: u[4], dxc[nc], aux[2].
    """

    source: str
    t: np.ndarray
    x: np.ndarray
    xc: np.ndarray
    r: np.ndarray
    host: np.ndarray

    def every(self, k: int) -> "Recording":
        """Every ``k``-th step (the first included)."""
        return Recording(self.source, self.t[::k], self.x[::k], self.xc[::k], self.r[::k], self.host[::k])

    def rounded(self) -> tuple:
        """(t, x, xc, r) rounded to single precision, as the float build receives them."""
        return tuple(np.asarray(a, np.float32).astype(float) for a in (self.t, self.x, self.xc, self.r))


def law_inputs(result, n: int, measured=()) -> tuple:
    """``n`` evenly spaced logged rows of a flight as the law read them: (t, x, xc, r).

    Parameters
    ----------
    result : SimulationResult
    n : int
        Rows, first and last included.
    measured : sequence of str
        Signals the law reads after the eq. 7 state (``Controller.measured``).
    """
    idx = np.linspace(0, len(result.t) - 1, n).astype(int)
    x = np.column_stack([result.states[idx]] + [result.signals[m][idx] for m in measured])
    return (np.ascontiguousarray(result.t[idx]), np.ascontiguousarray(x),
            np.ascontiguousarray(result.controller_states[idx]), np.ascontiguousarray(result.references[idx]))


def record(ctrl, result, model, n: int = STEPS, source: str = "") -> Recording:
    """A :class:`Recording` of ``n`` steps of ``result`` (a flight of ``ctrl`` with nominal ``model``),
    with the host law's outputs."""
    from .native import kernel_batch

    t, x, xc, r = law_inputs(result, n, ctrl.measured)
    u, dxc, aux = kernel_batch(ctrl, model, t, x, xc, r)
    return Recording(source, t, x, xc, r, np.column_stack([u, dxc, aux]))


def nominal_model(sc, ctrl):
    """The nominal vehicle model ``ctrl`` is given in scenario ``sc`` (its ``[model]`` applied to the plant's)."""
    from ..simulation.simulate import prepare

    return prepare(sc, ctrl)[2].model


def flight_for(ctrl, vehicle: str = "paper"):
    """The flight the inputs are recorded from: the 100-s spiral (eq. 79), or hover if the law diverges there.

    Returns
    -------
    (SimulationResult, str, Vehicle)
        The flight, its label and the controller's nominal model in it.
    """
    from ..scenario import load_scenario
    from ..simulation import simulate

    for name in ("spiral", "hover"):
        sc = load_scenario(name).with_changes(vehicle={"preset": vehicle})
        res = simulate(sc, ctrl)
        if getattr(res.status, "value", res.status) == "completed":
            break
    return res, f"{name} ({res.t[-1]:.0f} s, vehicle {vehicle!r})", nominal_model(sc, ctrl)


# --- the image ---------------------------------------------------------------------------------
def _template(name: str) -> str:
    return resources.files("fxtquad.codegen").joinpath("templates", "m4f", name).read_text()


def _c_values(a, single: bool) -> str:
    """The values of a 1-D array as C literals, exactly the values rounded to the build's precision (hex floats)."""
    a = np.asarray(a, float)
    if single:
        with np.errstate(over="ignore"):
            a = a.astype(np.float32).astype(float)
    suffix = "f" if single else ""

    def lit(v: float) -> str:
        if math.isnan(v):
            return "(0.0" + suffix + "/0.0" + suffix + ")"
        if math.isinf(v):
            return ("-" if v < 0 else "") + "(1.0" + suffix + "/0.0" + suffix + ")"
        return v.hex() + suffix

    return ", ".join(lit(float(v)) for v in a)


def _c_array(a: np.ndarray, single: bool) -> str:
    """Rows of C initialisers (``{...},`` per row) of a 2-D array (:func:`_c_values`)."""
    return ",\n".join("    {" + _c_values(row, single) + "}" for row in np.atleast_2d(a))


@dataclass(frozen=True)
class Image:
    """One build of the test image.

    Attributes
    ----------
    label : str
        ``float-O2``, ``float-Os``, ``double-O2`` or ``double-Os``.
    dir : Path
        Its build directory (sources, objects, ``image.elf``, ``link.map``).
    law_object : Path
        The law's object file (``NAME.o``).
    elf : Path
    warnings : str
        The compilers' diagnostics for the law (empty: none; the law is built with ``-Werror``).
    """

    label: str
    dir: Path
    law_object: Path
    elf: Path
    warnings: str


def _run(cmd, cwd=None) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd)
    if res.returncode != 0:
        last = (res.stderr.strip() or res.stdout.strip()).splitlines()[-1:] or [""]
        raise InputError(f"--target cortex-m4f: {Path(str(cmd[0])).name} failed: {last[0][:300]}")
    return res


def law_flags(label: str, name: str) -> list[str]:
    """Compiler flags of the law's object for a build: the target, strict warnings as errors, the optimisation.

    The float build adds ``-D<NAME>_FLOAT -Wdouble-promotion`` (no stray double arithmetic).
    """
    from .native import STRICT_FLAGS

    prec, opt = label.split("-")
    flags = [*M4_FLAGS, *STRICT_FLAGS, f"-{opt}", "-ffunction-sections", "-fdata-sections"]
    if prec == "float":
        flags += [f"-D{name.upper()}_FLOAT", "-Wdouble-promotion"]
    return flags


def build(export, rec: Recording | None, label: str, work, tl: dict | None = None) -> Image:
    """Compile the law and the harness for one build and link the test image.

    Parameters
    ----------
    export : CExport
    rec : Recording or None
        The inputs baked into the image (rounded to the build's precision); None: the lock-step
        image (``lockstep.c.j2``: its inputs come from the host, :class:`EmulatedController`).
    label : str
        One of :data:`BUILDS`.
    work : path
        Build directory (created).
    tl : dict, optional
        :func:`tools` (looked up if omitted).

    Raises
    ------
    InputError
        A tool is missing, or a compiler or the linker failed (a warning in the law is an error).
    """
    from jinja2 import Template

    from .native import write_export

    if label not in BUILDS:
        raise InputError(f"build: {label!r} is not one of {', '.join(BUILDS)}")
    tl = tl or tools()
    single = label.startswith("float")
    d = Path(work)
    d.mkdir(parents=True, exist_ok=True)
    write_export(export, d)
    name, nc = export.name, export.nc
    if rec is None:
        main = Template(_template("lockstep.c.j2"), keep_trailing_newline=True).render(
            name=name, nc=nc, nca=max(nc, 1), nx=export.nx)
    else:
        main = Template(_template("main.c.j2"), keep_trailing_newline=True).render(
            name=name, n=len(rec.t), nc=nc, nca=max(nc, 1), nx=export.nx, out_file="fq_out.bin",
            precision="float" if single else "double", t="    " + _c_values(rec.t, single),
            x=_c_array(rec.x, single), xc=_c_array(rec.xc if nc else np.zeros((len(rec.t), 1)), single),
            r=_c_array(rec.r, single))
    (d / f"{_MAIN}.c").write_text(main)
    (d / f"{_STARTUP}.s").write_text(_template("startup.s"))
    (d / "link.ld").write_text(_template("link.ld"))
    flags = law_flags(label, name)
    law_o = d / f"{name}.o"
    res = _run([tl["gcc"], *flags, "-fstack-usage", "-c", d / f"{name}.c", "-o", law_o])
    macro = [f"-D{name.upper()}_FLOAT"] if single else []
    # the harness is not the law: no -Werror; no memcpy/memset calls that would run inside the counted range
    _run([tl["gcc"], *M4_FLAGS, "-std=c99", "-O2", "-fno-tree-loop-distribute-patterns", *macro, "-c",
          d / f"{_MAIN}.c", "-o", d / f"{_MAIN}.o"])
    _run([tl["gcc"], *M4_FLAGS, "-c", d / f"{_STARTUP}.s", "-o", d / f"{_STARTUP}.o"])
    elf = d / "image.elf"
    _run([tl["gcc"], *M4_FLAGS, "-nostartfiles", "--specs=nano.specs", "-T", d / "link.ld", "-Wl,--gc-sections",
          f"-Wl,-Map={d / 'link.map'}", d / f"{_STARTUP}.o", d / f"{_MAIN}.o", law_o, "-lm", "-o", elf])
    return Image(label, d, law_o, elf, (res.stderr or "").strip())


def _symbols(nm: str, path: Path) -> dict:
    """name -> (address, size, type) of the sized symbols of an object or image."""
    out = {}
    for line in _run([nm, "-S", "--defined-only", path]).stdout.splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = (int(parts[0], 16), int(parts[1], 16), parts[2])
        elif len(parts) == 3:
            out.setdefault(parts[2], (int(parts[0], 16), 0, parts[1]))
    return out


@dataclass(frozen=True)
class Run:
    """What one run of an image under QEMU gave.

    Attributes
    ----------
    outputs : (n, 6 + nc) ndarray
        u[4], dxc[nc], aux[2] per recorded step, as the target computed them (float64 copies).
    instructions : (n,) ndarray of int
        Instructions executed per step, from the first instruction of ``NAME_step`` through its
        return, library routines included.
    div_sqrt : (n,) ndarray of int
        Of those, ``VDIV``/``VSQRT`` (14 cycles each on a Cortex-M4).
    by_function : dict
        Instructions over all steps per function (the law's and the library's).
    stack_bytes : int
        High-water mark of the stack below the harness's stack pointer [bytes], painted and read back.
    """

    outputs: np.ndarray
    instructions: np.ndarray
    div_sqrt: np.ndarray
    by_function: dict
    stack_bytes: int


_LOG = re.compile(rb"^(?:Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/[^\]]*\] ?(\S*)|0x([0-9a-f]+):  |(IN:))", re.M)
#: Counting modes: each translation block one instruction (``-singlestep``), or blocks of any
#: length, each counted by its instructions as QEMU disassembled it (``-d in_asm``): the same
#: counts (a test checks), with several times fewer log lines.
MODES = ("tb", "insn")


def run_image(image: Image, export, n: int, tl: dict | None = None, mode: str = "tb",
              timeout: float = 900.0) -> Run:
    """Run a test image under QEMU and count the instructions of every call of the law.

    QEMU logs every execution of a translation block (``-d exec,nochain``: with ``nochain``
    each one passes through the logger) whose address is in ``[__law_start, __law_end)``
    (``-dfilter``: the law and the library code linked after the harness, ``link.ld``). In
    mode ``insn`` a block is one instruction (``-singlestep``); in mode ``tb`` the block's
    instructions are read from its disassembly (``-d in_asm``, logged when it is
    translated). A step is everything from an entry of ``NAME_step`` to the next (the harness
    calls nothing else in the range between two calls), the last to the end of the run.

    Raises
    ------
    InputError
        QEMU failed, timed out, or the image did not write its outputs.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}")
    tl = tl or tools()
    syms = _symbols(tl["nm"], image.elf)
    lo, hi = syms["__law_start"][0], syms["__law_end"][0]
    entry = syms[f"{export.name}_step"][0] & ~1
    divsqrt = _div_sqrt_addresses(tl["objdump"], image.elf)
    out_bin = image.dir / "fq_out.bin"
    out_bin.unlink(missing_ok=True)
    log = ["-singlestep", "-d", "exec,nochain"] if mode == "insn" else ["-d", "in_asm,exec,nochain"]
    cmd = [tl["qemu"], "-machine", MACHINE, "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native", *log,
           "-dfilter", f"0x{lo:x}..0x{hi - 1:x}", "-D", "/dev/stdout", "-kernel", image.elf]
    proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=image.dir)
    blocks: dict = {}  # block address -> (instructions, of which VDIV/VSQRT)
    counts, divs, by_fn = [], [], {}
    cur = cur_div = -1
    block_addrs: list | None = None
    pending = b""
    try:
        while True:
            chunk = proc.stdout.read(1 << 22)
            if not chunk and not pending:
                break
            data = pending + chunk
            cut = data.rfind(b"\n") + 1 if chunk else len(data)
            pending, data = data[cut:], data[:cut]
            for m in _LOG.finditer(data):
                pcs, fn, addr, new_block = m.groups()
                if pcs is not None:
                    if block_addrs is not None:
                        blocks[block_addrs[0]] = (len(block_addrs), sum(a in divsqrt for a in block_addrs))
                        block_addrs = None
                    pc = int(pcs, 16)
                    size, div = (1, int(pc in divsqrt)) if mode == "insn" else blocks[pc]
                    if pc == entry:
                        if cur >= 0:
                            counts.append(cur)
                            divs.append(cur_div)
                        cur = cur_div = 0
                    if cur >= 0:
                        cur += size
                        cur_div += div
                        by_fn[fn] = by_fn.get(fn, 0) + size
                elif addr is not None:
                    if block_addrs is not None:
                        block_addrs.append(int(addr, 16))
                elif new_block is not None:
                    if block_addrs:
                        blocks[block_addrs[0]] = (len(block_addrs), sum(a in divsqrt for a in block_addrs))
                    block_addrs = []
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = proc.stderr.read().decode(errors="replace").strip()
    if cur >= 0:
        counts.append(cur)
        divs.append(cur_div)
    if proc.returncode != 0 or not out_bin.exists():
        raise InputError(f"--target cortex-m4f: the {image.label} image failed under QEMU (exit "
                         f"{proc.returncode}): {err.splitlines()[-1:] or 'no output'}")
    raw = out_bin.read_bytes()
    magic, steps, stack, size = np.frombuffer(raw[:16], np.uint32)
    if magic != 0x4D344631 or steps != n or len(counts) != n:
        raise InputError(f"--target cortex-m4f: the {image.label} image wrote {steps} steps and ran {len(counts)} "
                         f"(expected {n})")
    y = np.frombuffer(raw[16:], np.float32 if size == 4 else np.float64).astype(float)
    y = y[: n * (6 + export.nc)].reshape(n, 6 + export.nc)
    by_fn = {k.decode(): v for k, v in sorted(by_fn.items(), key=lambda kv: -kv[1])}
    return Run(y, np.array(counts), np.array(divs), by_fn, int(stack))


def _div_sqrt_addresses(objdump: str, elf: Path) -> frozenset:
    """Addresses of the image's ``vdiv``/``vsqrt`` instructions (14 cycles each on a Cortex-M4)."""
    out = _run([objdump, "-d", "--no-show-raw-insn", elf]).stdout
    return frozenset(int(m.group(1), 16) for m in re.finditer(r"^\s*([0-9a-f]+):\s+v(?:div|sqrt)\.f32", out, re.M))


def _f64_instructions(objdump: str, obj: Path) -> list[str]:
    """Double-precision VFP instructions in an object (none can run on an fpv4-sp FPU)."""
    out = _run([objdump, "-d", "--no-show-raw-insn", obj]).stdout
    return sorted({m.group(1) for m in re.finditer(r"^\s*[0-9a-f]+:\s+(v\w+\.f64)", out, re.M)})


def _section_sizes(size: str, obj: Path) -> dict:
    """Section -> bytes of an object (``size -A``), ``.text.*`` summed into ``.text`` and so on."""
    out = {}
    for line in _run([size, "-A", obj]).stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            base = "." + parts[0].split(".")[1]
            out[base] = out.get(base, 0) + int(parts[1])
    return out


def stack_usage_bound(su: Path) -> int | None:
    """Sum of the law's frames from ``-fstack-usage`` [bytes]: a bound on any call into it (no recursion;
    library routines not included). None if a frame is dynamic."""
    rows = [ln.split("\t") for ln in su.read_text().splitlines() if ln.strip()]
    if any(r[2].strip() != "static" for r in rows):
        return None
    return sum(int(r[1]) for r in rows)


def cycle_estimate(instructions: float, div_sqrt: float) -> float:
    """A lower bound on Cortex-M4 cycles from counted instructions: 1 each, 14 per VDIV/VSQRT.

    An estimate (loads, branches and multi-cycle instructions cost more on the core), not a measurement.
    """
    return float(instructions + (DIV_SQRT_CYCLES - 1) * div_sqrt)


def errors(target: np.ndarray, host: np.ndarray) -> np.ndarray:
    """Per step and output ``|target - host| / max(|host|, RMS of that output over the steps)``.

    The RMS floor keeps outputs that cross zero (an integral rate, a desired angle) from
    reporting the relative error of a value that is itself only rounding noise; an output that
    is zero on every step compares absolutely. Non-finite in one and not the other: inf.
    """
    with np.errstate(all="ignore"):
        scale = np.sqrt(np.mean(np.where(np.isfinite(host), host, 0.0) ** 2, axis=0))
        den = np.maximum(np.abs(host), np.where(scale > 0, scale, 1.0))
        e = np.abs(target - host) / den
    same = (target == host) | (np.isnan(target) & np.isnan(host))
    return np.where(same, 0.0, np.where(np.isfinite(e), e, np.inf))


def output_names(export) -> list[str]:
    """Names of the outputs in the harness's order: u0..u3, ``d<state>`` per controller state, aux0, aux1."""
    return ["u0 thrust", "u1", "u2", "u3"] + [f"d{s}" for s in export.state_names] + ["phi_d", "theta_d"]


def measure(ctrl, vehicle, export, rec: Recording, labels=BUILDS, work=None, tl: dict | None = None,
            scratch=None) -> dict:
    """Build, run and measure every build: the per-build part of ``embedded.json`` for one law.

    The float builds run every recorded step, the double builds every :data:`DOUBLE_EVERY`-th.

    Returns
    -------
    dict
        Per build label: ``steps``; ``instructions_per_step`` (``median``, ``max``, ``min``),
        ``div_sqrt_per_step`` (``median``, ``max``), ``cycles_estimate_per_step`` (``median``,
        ``max``: a lower bound, :func:`cycle_estimate`) and ``us_at_168mhz_estimate`` (of the
        max); ``flash_bytes`` (``.text`` + ``.rodata`` of the law's object), ``ram_bytes``
        (its ``.data`` + ``.bss``, 0 by construction, plus ``state_bytes``, the caller's
        ``NAME_state``); ``stack_bytes`` (high-water mark measured on the target, library
        routines included) and ``stack_bound_bytes`` (``-fstack-usage``, the law's frames
        only); ``library_calls`` (what the law's object calls), ``double_calls``
        (double-precision routines in the image, and any f64 instruction of the law),
        ``warnings``; ``max_rel_error`` (:func:`errors` against the host's compiled law on the
        recorded inputs) and ``rel_error`` per output; for the float builds also
        ``max_rel_error_float_inputs`` (against the host's compiled law on the inputs rounded to
        float: the error of the float arithmetic alone) and ``max_rel_error_host_float`` (against
        the same C's float build on the host); ``top_functions`` (share of the instructions).
    """
    from .native import kernel_batch

    tl = tl or tools()
    work = Path(work or tempfile.mkdtemp(prefix=f"fxtquad-m4f-{export.name}-"))
    names = output_names(export)
    host_float = host_float_outputs(export, rec, scratch or work)
    u, dxc, aux = kernel_batch(ctrl, vehicle, *rec.rounded())
    rounded = np.column_stack([u, dxc, aux])
    out: dict = {}
    for label in labels:
        single = label.startswith("float")
        k = 1 if single else DOUBLE_EVERY
        sub = rec.every(k)
        img = build(export, sub, label, work / label, tl)
        run = run_image(img, export, len(sub.t), tl)
        secs = _section_sizes(tl["size"], img.law_object)
        calls = sorted(ln.split()[-1] for ln in _run([tl["nm"], "-u", img.law_object]).stdout.splitlines() if ln.strip())
        harness = set(_symbols(tl["nm"], img.dir / f"{_MAIN}.o")) | set(_symbols(tl["nm"], img.dir / f"{_STARTUP}.o"))
        doubles = sorted(s for s, (_, _, typ) in _symbols(tl["nm"], img.elf).items()
                         if typ in "Tt" and s not in harness and is_double_routine(s))
        doubles += _f64_instructions(tl["objdump"], img.law_object)
        err = errors(run.outputs, sub.host)
        cyc = [cycle_estimate(i, d) for i, d in zip(run.instructions, run.div_sqrt)]
        total = sum(run.by_function.values())
        state_bytes = (4 if single else 8) * max(export.nc, 1)
        b = {
            "steps": len(sub.t),
            "instructions_per_step": {"median": float(np.median(run.instructions)),
                                      "max": int(run.instructions.max()), "min": int(run.instructions.min())},
            "div_sqrt_per_step": {"median": float(np.median(run.div_sqrt)), "max": int(run.div_sqrt.max())},
            "cycles_estimate_per_step": {"median": float(np.median(cyc)), "max": float(max(cyc))},
            "us_at_168mhz_estimate": float(max(cyc)) / CLOCK_HZ * 1e6,
            "flash_bytes": secs.get(".text", 0) + secs.get(".rodata", 0),
            "text_bytes": secs.get(".text", 0),
            "ram_bytes": secs.get(".data", 0) + secs.get(".bss", 0) + state_bytes,
            "state_bytes": state_bytes,
            "stack_bytes": run.stack_bytes,
            "stack_bound_bytes": stack_usage_bound(img.law_object.with_suffix(".su")),
            "library_calls": calls,
            "double_calls": doubles,
            "warnings": img.warnings,
            "max_rel_error": float(np.max(err)),
            "rel_error": {nm: float(np.max(err[:, j])) for j, nm in enumerate(names)},
        }
        if single:
            b["max_rel_error_float_inputs"] = float(np.max(errors(run.outputs, rounded)))
            b["max_rel_error_host_float"] = float(np.max(errors(run.outputs, host_float)))
        b["top_functions"] = {fn: round(c / total, 4) for fn, c in list(run.by_function.items())[:6]}
        out[label] = b
    return out


def host_float_outputs(export, rec: Recording, work) -> np.ndarray:
    """The float build of the same C compiled for the host (system compiler, host libm) on the recorded inputs."""
    from .native import compile_shared

    law = compile_shared(export, single=True, work_dir=Path(work) / "host-f32")
    u, dxc, aux = law.batch(rec.t, rec.x, rec.xc, rec.r)
    return np.column_stack([u, dxc, aux])


class EmulatedController(PythonController):
    """The float build flown by the simulator through the emulator, in lock-step (a Python controller).

    A :func:`build` of the lock-step image (``rec=None``) runs under QEMU (no tracing); each
    control step sends ``t, x, xc, r`` rounded to float through a FIFO, the image steps the law
    and sends ``u, dxc, aux`` back. The initial controller state comes from the same C compiled
    for the host (``NAME_initial_state``). Use as a context manager (QEMU is stopped on exit).

    Parameters
    ----------
    image : Image
        The lock-step image (a float build).
    export : CExport
    host_law : NativeLaw
        The host build of the same export (for the initial state).
    tl : dict, optional
        :func:`tools`.
    """

    def __init__(self, image: Image, export, host_law, tl: dict | None = None):
        self.image, self.export, self.host_law = image, export, host_law
        self.name = export.controller + "[m4f-emulated]"
        self.state_names = export.state_names
        self.measured = export.measured
        self._tl = tl or tools()
        self._proc = None
        self._nout = 6 + export.nc

    def __enter__(self):
        import os

        for f in ("fq_in", "fq_out"):
            p = self.image.dir / f
            p.unlink(missing_ok=True)
            os.mkfifo(p)
        cmd = [self._tl["qemu"], "-machine", MACHINE, "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
               "-serial", "none", "-semihosting-config", "enable=on,target=native", "-kernel", self.image.elf]
        self._proc = subprocess.Popen([str(c) for c in cmd], cwd=self.image.dir, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE)
        self._in = os.open(self.image.dir / "fq_in", os.O_WRONLY)  # the image opens fq_in first, then fq_out
        self._out = os.open(self.image.dir / "fq_out", os.O_RDONLY)
        return self

    def __exit__(self, *exc):
        import os

        os.close(self._in)  # end of input: the image returns
        try:
            self._proc.wait(timeout=30)
        finally:
            if self._proc.poll() is None:
                self._proc.kill()
                self._proc.wait()
            os.close(self._out)
        return False

    def initial_state(self, x0, r0, vehicle):
        """``NAME_initial_state`` of the host build (the vehicle is baked in)."""
        return self.host_law.initial_state(x0, r0)

    def law(self, t, x, xc, r, vehicle):
        """One step on the emulated Cortex-M4F; the vehicle argument is ignored (baked in at export)."""
        import os

        msg = np.concatenate([[t], x, xc, r]).astype(np.float32).tobytes()
        os.write(self._in, msg)
        need = 4 * self._nout
        buf = b""
        while len(buf) < need:
            chunk = os.read(self._out, need - len(buf))
            if not chunk:
                raise RuntimeError("the emulated image stopped")
            buf += chunk
        y = np.frombuffer(buf, np.float32).astype(float)
        nc = self.export.nc
        return y[:4].copy(), y[4:4 + nc].copy(), y[4 + nc:].copy()


def lockstep_spiral(ctrl, vehicle: str = "paper", work=None, tl: dict | None = None) -> dict:
    """The float build flying the 100-s spiral through the emulator in lock-step, against the host's float C.

    Returns
    -------
    dict
        ``flight``, ``status``, ``position_rms`` [m] of the emulated flight, of the host float C
        flight and of the double kernel, ``max_state_diff`` (largest difference of any state at
        any logged step between the emulated and the host float C flights) and ``seconds``.
    """
    import time

    from ..scenario import load_scenario
    from ..simulation import simulate
    from .emit import generate
    from .native import NativeController, compile_shared

    tl = tl or tools()
    work = Path(work or tempfile.mkdtemp(prefix="fxtquad-m4f-lockstep-"))
    sc = load_scenario("spiral").with_changes(vehicle={"preset": vehicle})
    exp = generate(ctrl, nominal_model(sc, ctrl))
    host = compile_shared(exp, single=True, work_dir=work / "host-f32")
    img = build(exp, None, "float-O2", work / "lockstep", tl)
    ref = simulate(sc, ctrl)
    hf = simulate(sc, NativeController(host))
    t0 = time.perf_counter()
    with EmulatedController(img, exp, host, tl) as emu:
        em = simulate(sc, emu)
    secs = time.perf_counter() - t0
    n = min(len(em.t), len(hf.t))
    return {"flight": "spiral 100 s (" + vehicle + "), emulator in lock-step",
            "status": getattr(em.status, "value", str(em.status)),
            "position_rms_emulated": em.metrics["position_rms"], "position_rms_host_float": hf.metrics["position_rms"],
            "position_rms_double": ref.metrics["position_rms"],
            "max_state_diff": float(np.max(np.abs(em.states[:n] - hf.states[:n]))), "seconds": secs}


# --- closed loop ---------------------------------------------------------------------------------
#: Conditions of the benchmark's hover task flown in the closed-loop check (sample 0 of each): a
#: wrong nominal model (in still air the vehicle starts on the set-point and never leaves it: a
#: tracking RMS of exactly 0 in double, ~1e-7 m of float rounding, which says nothing of the law).
LOOP_CONDITIONS = ("model-error",)
#: A closed-loop flight is judged relatively when the double flight's tracking RMS is above this [m].
LOOP_RMS_FLOOR = 1e-6
#: Targets: the float flight's tracking RMS within 1 % of the double one's (else within LOOP_RMS_FLOOR).
LOOP_REL_TOL = 0.01


def closed_loop_scenarios(vehicle: str = "paper") -> list:
    """(label, scenario) of the closed-loop check: the 100-s spiral (eq. 79) with ``vehicle``, then the
    benchmark's hover task (suite ``fxtquad-1``, test split) on each of its vehicles under each of
    :data:`LOOP_CONDITIONS` (sample 0)."""
    from ..scenario.suite import load_suite
    from ..scenario import load_scenario

    out = [(f"spiral 100 s ({vehicle})", load_scenario("spiral").with_changes(vehicle={"preset": vehicle}))]
    for job in load_suite().jobs("test", "pid", tasks=["hover"]):
        if job.condition in LOOP_CONDITIONS and job.sample == 0:
            out.append((f"hover ({job.vehicle}, {job.condition})", job.scenario))
    return out


def closed_loop(ctrl, vehicle: str = "paper", work=None, flights: int | None = None) -> list[dict]:
    """The float build flying each :func:`closed_loop_scenarios` flight against the double kernel.

    The float C is the export compiled for the host (:class:`~fxtquad.codegen.native.NativeController`
    on the engine's Python path), each flight with its own vehicle's constants baked in: the
    same source and precision as the target image (:func:`measure` reports how far the host's
    float build is from the emulated one, step by step: ``max_rel_error_host_float``).

    ``flights``: only the first that many (the spiral first; default all).

    Returns
    -------
    list of dict
        Per flight: ``flight``, ``status`` of both, ``position_rms`` [m] of the double kernel and
        of the float C, ``abs_diff`` [m] and ``rel_diff`` (``|float - double| / double``),
        ``judged`` (False when the double flight failed: it left the task) and ``ok``
        (within :data:`LOOP_REL_TOL`, or :data:`LOOP_RMS_FLOOR` absolute when the double RMS is below it).
    """
    from ..simulation import simulate
    from .emit import generate
    from .native import NativeController, compile_shared

    work = Path(work or tempfile.mkdtemp(prefix="fxtquad-m4f-loop-"))
    rows = []
    for k, (label, sc) in enumerate(closed_loop_scenarios(vehicle)[:flights]):
        ref = simulate(sc, ctrl)
        exp = generate(ctrl, nominal_model(sc, ctrl))  # the model the kernel flew with (not the plant's vehicle)
        law = compile_shared(exp, single=True, work_dir=work / f"loop{k}")
        flown = simulate(sc, NativeController(law))
        a, b = ref.metrics["position_rms"], flown.metrics["position_rms"]
        diff = abs(b - a)
        rel = diff / a if a > LOOP_RMS_FLOOR else None
        judged = not ref.metrics["failed"]
        rows.append({"flight": label, "status_double": getattr(ref.status, "value", str(ref.status)),
                     "status_float": getattr(flown.status, "value", str(flown.status)),
                     "position_rms_double": a, "position_rms_float": b, "abs_diff": diff, "rel_diff": rel,
                     "judged": judged,
                     "ok": (rel <= LOOP_REL_TOL) if rel is not None else diff <= LOOP_RMS_FLOOR})
    return rows


def report(ctrl, vehicle: str = "paper", *, steps: int = STEPS, labels=BUILDS, loop: bool | int = True,
           work=None, flight=None, name: str | None = None, lockstep: bool = False) -> dict:
    """Everything ``embedded.json`` holds for one law (module docstring).

    Parameters
    ----------
    ctrl : KernelController
    vehicle : str
        Vehicle preset of the recorded flight (and of the constants baked in).
    steps : int
        Recorded steps (:data:`STEPS`).
    labels : sequence of str
        Builds (:data:`BUILDS`).
    loop : bool or int
        Also fly the closed-loop check (:func:`closed_loop`); an int: its first that many flights.
    work : path, optional
        Build directory, kept (default: a temporary one, removed).
    flight : tuple, optional
        :func:`flight_for`'s result, if the caller has flown it already.
    name : str, optional
        C prefix of the export (``export-c --name``; default from the controller).
    lockstep : bool
        Also fly the 100-s spiral through the emulator in lock-step (:func:`lockstep_spiral`,
        key ``closed_loop_emulated``).

    Raises
    ------
    InputError
        Missing tools or a failed build (one line).
    """
    from .emit import generate

    if work is None:  # nothing to keep: build in a temporary directory, removed afterwards
        with tempfile.TemporaryDirectory(prefix="fxtquad-m4f-") as tmp:
            return report(ctrl, vehicle, steps=steps, labels=labels, loop=loop, work=tmp, flight=flight, name=name,
                          lockstep=lockstep)
    tl = tools()
    work = Path(work)
    res, source, model = flight or flight_for(ctrl, vehicle)
    rec = record(ctrl, res, model, steps, source)
    exp = generate(ctrl, model, name=name, vehicle_label=f"preset {vehicle!r}")
    version = _run([tl["gcc"], "--version"]).stdout.splitlines()[0]
    qemu = _run([tl["qemu"], "--version"]).stdout.splitlines()[0]
    out = {
        "controller": ctrl.name, "c_name": exp.name, "vehicle": vehicle, "recorded_from": source,
        "recorded_steps": steps, "double_builds_run_every": DOUBLE_EVERY,
        "compiler": version, "flags": " ".join(M4_FLAGS), "libc": "newlib-nano (--specs=nano.specs), newlib libm",
        "emulator": f"{qemu}, machine {MACHINE}",
        "counting": "QEMU TCG logs every executed translation block in the law's address range "
                    "(-d in_asm,exec,nochain -dfilter), each counted by its instructions",
        "cycle_basis": f"estimate, not a measurement: 1 cycle per instruction, {DIV_SQRT_CYCLES} per VDIV/VSQRT.F32 "
                       f"(Cortex-M4 TRM), at {CLOCK_HZ / 1e6:.0f} MHz (STM32F405); a lower bound",
    }
    scratch = Path(tempfile.mkdtemp(prefix="fxtquad-m4f-host-"))  # host builds: not part of the output
    try:
        out["builds"] = measure(ctrl, model, exp, rec, labels, work, tl, scratch)
        if loop:
            out["closed_loop"] = closed_loop(ctrl, vehicle, scratch, None if loop is True else int(loop))
        if lockstep:
            out["closed_loop_emulated"] = lockstep_spiral(ctrl, vehicle, scratch, tl)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return out



def summary_lines(rep: dict) -> list[str]:
    """What ``export-c --target cortex-m4f`` prints: one line per build, one per closed-loop flight."""
    out = [f"{rep['controller']} on {rep['emulator']}; inputs: {rep['recorded_steps']} steps of {rep['recorded_from']}"]
    for label, b in rep["builds"].items():
        ips = b["instructions_per_step"]
        err = f"max error {b['max_rel_error']:.2g} of host double"
        if "max_rel_error_float_inputs" in b:
            err += f" ({b['max_rel_error_float_inputs']:.2g} on float-rounded inputs)"
        out.append(f"{label}: {ips['median']:.0f} instructions/step median, {ips['max']} max (counted; "
                   f"~{b['us_at_168mhz_estimate']:.1f} us at 168 MHz, an estimate); flash {b['flash_bytes']} B, "
                   f"RAM {b['ram_bytes']} B, stack {b['stack_bytes']} B; "
                   f"double calls: {', '.join(b['double_calls'][:4]) + (' ...' if len(b['double_calls']) > 4 else '') or 'none'}; "
                   f"{err}")
    for row in rep.get("closed_loop", []):
        diff = f"{row['rel_diff']:.2g} relative" if row["rel_diff"] is not None else f"{row['abs_diff']:.2g} m"
        out.append(f"closed loop, {row['flight']}: position RMS {row['position_rms_double']:.6g} m (double) vs "
                   f"{row['position_rms_float']:.6g} m (float C): {diff}"
                   + ("" if row["judged"] else " (the double flight fails this task: not judged)"))
    emu = rep.get("closed_loop_emulated")
    if emu:
        out.append(f"closed loop, {emu['flight']} ({emu['seconds']:.0f} s): position RMS "
                   f"{emu['position_rms_emulated']:.9g} m, same C on the host {emu['position_rms_host_float']:.9g} m, "
                   f"double {emu['position_rms_double']:.9g} m; largest state difference from the host flight "
                   f"{emu['max_state_diff']:.2g}")
    return out
