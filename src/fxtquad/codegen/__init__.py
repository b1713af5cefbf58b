"""C code generation: the built-in controllers as dependency-free C99 (``fxtquad export-c``).

* :mod:`.translate` -- the kernel's Python source -> C functions;
* :mod:`.emit` -- header, source and README around the translated law;
* :mod:`.native` -- compile the generated C with the system compiler and call it
  through ctypes, to check it against the simulator's kernel.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .emit import DOUBLE_ATOL, DOUBLE_RTOL, FLOAT_RTOL, FLOAT_UNSUPPORTED, CExport, c_identifier, float_accurate, generate
from .translate import UnsupportedError

_C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum extern float for goto
if inline int long register restrict return short signed sizeof static struct switch typedef union unsigned
void volatile while""".split())


def load_gains(controller: str, path=None):
    """A compiled controller (a built-in, a plugin or a ``module:attr`` kernel) with gains from a TOML file.

    Parameters
    ----------
    controller : str
        Registry name (``"fxt-ibs"``, ...) or ``"module:attr"``.
    path : path, optional
        TOML file, e.g. ``k1_xy = 3.0``; keys and values are validated against the
        controller's gains class (strict, unknown keys rejected). None: the defaults.

    Returns
    -------
    KernelController
        The controller built with those gains.

    Raises
    ------
    InputError
        Unknown controller, unreadable or invalid file, a bad key or value, or a key
        the controller fixes set to another value (``integral = false`` for ``fxt-ibs``:
        :meth:`fxtquad.control.base.KernelController.make_gains`): one line naming it.
    """
    from ..control import make_controller
    from ..control.base import KernelController
    from ..scenario.config import read_gains_file

    ctrl = make_controller(controller)
    if getattr(ctrl, "solves_online", False):
        raise InputError(f"--controller: {controller!r} solves an optimisation problem at every step "
                         "(OSQP/CasADi), which has no dependency-free C export; only kernels export")
    if not isinstance(ctrl, KernelController):
        raise InputError(f"--controller: {controller!r} is not a compiled controller (a kernel: "
                         "fxtquad.control.kernel); a law written in Python cannot be exported")
    if path is None:
        return ctrl
    # the same reading and the same rules as `run --gains` (a key the law fixes is refused)
    return make_controller(controller, read_gains_file(path))


def check_name(name: str) -> str:
    """Validate a C prefix (``--name``): an identifier that is not a C keyword.

    Raises
    ------
    InputError
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name) or name in _C_KEYWORDS:
        raise InputError(f"--name: {name!r} is not a usable C identifier (letters, digits, _; not a keyword)")
    return name


@dataclass(frozen=True)
class CheckReport:
    """Result of compiling an export and comparing it with the simulator's kernel.

    Attributes
    ----------
    double, single : Comparison
        The double and float builds against the float64 kernel.
    double_ok, single_ok : bool
        Within :data:`DOUBLE_RTOL`/:data:`DOUBLE_ATOL`, and within :data:`FLOAT_RTOL`
        of each output's scale (None when the float build is not claimed accurate);
        both also need every output finite where the kernel's is and non-finite where it is not.
    """

    double: object
    single: object
    double_ok: bool
    single_ok: bool | None

    @property
    def ok(self) -> bool:
        """Whether every claimed build passed."""
        return self.double_ok and self.single_ok is not False

    def lines(self) -> list[str]:
        """What ``--check`` prints: every number the verdict is decided by, then the verdict."""
        d, s = self.double, self.single
        out = [f"double build: max relative error {d.max_rel:.3g} (tolerance {DOUBLE_RTOL:g}), max absolute error "
               f"{d.max_abs_small:.3g} on near-zero outputs (tolerance {DOUBLE_ATOL:g}), {d.nonfinite_mismatch} "
               f"outputs finite in one and not the other (tolerance 0), on {d.cases} states: "
               f"{'ok' if self.double_ok else 'FAILED'}"]
        verdict = {True: "ok", False: "FAILED", None: "not claimed for this controller"}[self.single_ok]
        out.append(f"float build: worst error {s.worst_scaled:.3g} of the output's scale (tolerance {FLOAT_RTOL:g}), "
                   f"{s.nonfinite_mismatch} outputs finite in one and not the other (tolerance 0): {verdict}")
        return out

    def why(self) -> str:
        """One line saying which build failed and by which number ('' when :attr:`ok`)."""
        d, s = self.double, self.single
        reasons = []
        if not self.double_ok:
            if d.nonfinite_mismatch:
                reasons.append(f"the double build has {d.nonfinite_mismatch} outputs finite in one of C and kernel "
                               "and not in the other")
            if d.max_rel > DOUBLE_RTOL:
                reasons.append(f"the double build's relative error {d.max_rel:.3g} exceeds {DOUBLE_RTOL:g}")
            if d.max_abs_small > DOUBLE_ATOL:
                reasons.append(f"the double build's absolute error {d.max_abs_small:.3g} exceeds {DOUBLE_ATOL:g}")
        if self.single_ok is False:
            if s.nonfinite_mismatch:
                reasons.append(f"the float build has {s.nonfinite_mismatch} outputs non-finite where the kernel's "
                               "are finite, or the reverse (a gain or vehicle constant beyond float's range, "
                               "3.4e38, overflows)")
            if s.worst_scaled > FLOAT_RTOL:
                reasons.append(f"the float build's worst error {s.worst_scaled:.3g} exceeds {FLOAT_RTOL:g} of the "
                               "output's scale")
        return "; ".join(reasons)


def check_export(ctrl, vehicle, export: CExport, n: int = 100_000, seed: int = 11) -> CheckReport:
    """Compile both builds (strict flags) and compare them with the kernel on ``n`` random cases.

    Raises
    ------
    InputError
        No C compiler, or the source does not compile under the strict flags.
    """
    from .native import compare_with_kernel, compile_shared

    try:
        f64 = compile_shared(export)
        f32 = compile_shared(export, single=True)
    except RuntimeError as err:  # e.g. a gain the float build cannot represent
        first = next((ln for ln in str(err).splitlines() if "error" in ln), str(err).splitlines()[-1])
        raise InputError(f"--check: the exported C does not compile strictly: {first.strip()[:300]}") from None
    d = compare_with_kernel(ctrl, vehicle, f64, n, seed)
    s = compare_with_kernel(ctrl, vehicle, f32, n, seed)
    single_ok = None if not float_accurate(ctrl) else (s.nonfinite_mismatch == 0
                                                             and s.worst_scaled <= FLOAT_RTOL)
    return CheckReport(d, s, d.within(DOUBLE_RTOL, DOUBLE_ATOL), single_ok)


#: ``--target`` values: the C files only, or also built, run and measured for a Cortex-M4F (:mod:`.cortex_m4`).
TARGETS = ("c99", "cortex-m4f")


def export_c(controller: str, out_dir, *, gains=None, vehicle: str = "paper", name: str | None = None,
             force: bool = False, command: str = "fxtquad.codegen.export_c", target: str = "c99",
             closed_loop: bool = True) -> dict:
    """Export a compiled controller as C99 files in ``out_dir``.

    A law of one's own (:func:`fxtquad.control.kernel`) exports as a built-in does when it
    stays in the translator's subset (:mod:`.translate`); otherwise it is refused in one line
    naming the construct, the file and the line.

    ``out_dir`` is an output directory as every other (:func:`fxtquad.outputs.staged_output`,
    docs/outputs.md): written whole with a ``manifest.json`` or not at all; a directory
    holding other files is refused unless ``force`` (which replaces it), and it may not
    contain the gains file.

    Parameters
    ----------
    controller : str
        Registry name or ``"module:attr"``.
    out_dir : path
        Directory for ``<name>.h``, ``<name>.c``, ``README.md`` and ``manifest.json``.
    gains : path, optional
        Gains TOML (see :func:`load_gains`).
    vehicle : str
        Vehicle preset whose constants are baked in (``fxtquad.plant.vehicle.PRESETS``).
    name : str, optional
        C prefix; default from the controller name (``fxt-ibs`` -> ``fxt_ibs``).
    force : bool
        Replace a non-empty directory that is not a complete fxtquad output.
    command : str
        Recorded in the manifest.
    target : str
        ``"c99"``: the files only. ``"cortex-m4f"``: also the Cortex-M4F test images (float and
        double, ``-O2`` and ``-Os``, in ``cortex-m4f/``), run under QEMU and measured into
        ``embedded.json`` (:func:`.cortex_m4.report`; needs ``arm-none-eabi-gcc``, newlib and
        ``qemu-system-arm``).
    closed_loop : bool
        With ``target="cortex-m4f"``: also fly the float build against the double kernel
        (:func:`.cortex_m4.closed_loop`), and the spiral through the emulator in lock-step
        (:func:`.cortex_m4.lockstep_spiral`).

    Returns
    -------
    dict
        ``export`` (:class:`CExport`), ``controller``, ``vehicle`` (the objects used),
        ``files`` (file name -> path) and, for ``cortex-m4f``, ``embedded`` (the report).

    Raises
    ------
    InputError
        Any bad input (one line naming it); nothing is written.
    """
    from ..outputs import check_target, staged_output
    from ..plant.vehicle import get_vehicle
    from .native import write_export

    protect = (gains,) if gains is not None else ()
    if target not in TARGETS:
        raise InputError(f"--target: {target!r} is not one of {', '.join(TARGETS)}")
    check_target(out_dir, force=force, protect=protect)  # before any work
    if target == "cortex-m4f":
        from .cortex_m4 import tools

        tools()  # the cross tools and QEMU, before any work
    ctrl = load_gains(controller, gains)
    veh = get_vehicle(vehicle)
    if name is not None:
        check_name(name)
    try:
        exp = generate(ctrl, veh, name=name, vehicle_label=f"preset {vehicle!r}",
                       gains_label=f"from {Path(gains).name}" if gains else "defaults")
    except UnsupportedError as err:  # a kernel outside the subset: a defect, said in one line
        raise InputError(f"--controller: {controller!r} cannot be translated: {err}") from None
    embedded = None
    with staged_output(out_dir, command=command, force=force, protect=protect) as tmp:
        write_export(exp, tmp)
        if target == "cortex-m4f":
            import json

            from ..jsonsafe import json_safe
            from .cortex_m4 import report

            embedded = report(ctrl, vehicle, loop=closed_loop, work=Path(tmp) / "cortex-m4f", name=name,
                              lockstep=closed_loop)
            (Path(tmp) / "embedded.json").write_text(json.dumps(json_safe(embedded), indent=1, allow_nan=False)
                                                     + "\n")
    files = {fname: Path(out_dir) / fname for fname in exp.files}
    if embedded is not None:
        files["embedded.json"] = Path(out_dir) / "embedded.json"
    return {"export": exp, "controller": ctrl, "vehicle": veh, "files": files, "embedded": embedded}


__all__ = ["CExport", "CheckReport", "DOUBLE_ATOL", "TARGETS", "DOUBLE_RTOL", "FLOAT_RTOL", "FLOAT_UNSUPPORTED",
           "UnsupportedError", "c_identifier", "check_export", "check_name", "export_c", "generate", "load_gains"]
