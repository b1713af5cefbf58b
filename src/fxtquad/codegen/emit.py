"""Assemble the exported C: ``<name>.h``, ``<name>.c`` and a README.

The law itself comes from :mod:`.translate` (the kernel's Python source); this module
adds what a flight computer needs around it (the file skeletons are the jinja2 templates
in ``codegen/templates``): the header with the layouts, the
precision switch, the baked-in gains and vehicle constants, ``<name>_initial_state``
and a caller-owned state struct with an ``<name>_update`` that advances the
controller state exactly as the simulator does (``xc += dt * dxc``).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import re
from dataclasses import dataclass
from functools import lru_cache

from ..control.base import KernelController
from ..errors import InputError
from ..plant.quadrotor import STATE_NAMES
from .recipes import init_recipe
from .translate import MATH_MACROS, Translator, UnsupportedError, real_literal

#: r (reference) layout, as in fxtquad.reference.base
REF_LAYOUT = [("0..2", "position x, y, z", "m"), ("3..5", "velocity", "m/s"), ("6..8", "acceleration", "m/s^2"),
              ("9..11", "jerk", "m/s^3"), ("12..14", "snap", "m/s^4"), ("15", "yaw psi", "rad"),
              ("16", "yaw rate", "rad/s"), ("17", "yaw acceleration", "rad/s^2")]
_STATE_UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "dphi": "rad/s", "dtheta": "rad/s",
                "dpsi": "rad/s", "x": "m", "y": "m", "z": "m", "dx": "m/s", "dy": "m/s", "dz": "m/s",
                "ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2"}
#: What each plant measurement a law may read after the eq. 7 state is (header comment).
_MEASURED_WHAT = {"ax": "specific force, body x (accelerometer)", "ay": "specific force, body y (accelerometer)",
                  "az": "specific force, body z (accelerometer)"}
_VEHICLE_UNITS = {"m": "kg", "Jx": "kg m^2", "Jy": "kg m^2", "Jz": "kg m^2", "l": "m", "g": "m/s^2"}

#: Tolerances of the double build against the kernel: relative, else absolute.
DOUBLE_RTOL = 1e-12
DOUBLE_ATOL = 1e-15
#: Documented tolerance of the single-precision build against the float64 kernel, per
#: output: |c - kernel| <= FLOAT_RTOL * max(|kernel|, scale), scale = the output's RMS
#: over the random cases (docs/export-c.md). The worst cases are small errors far from
#: the origin: a position of 50 m is only known to 4e-6 m in float, so an error of 1e-3 m
#: is computed to ~3e-3 of itself; without such cases the float build agrees to <= 4e-5.
FLOAT_RTOL = 5e-3
#: Controllers whose float build is not claimed to be accurate: the paper's law regularises 1/v
#: with eps = 1e-6, units of v^2, below single-precision resolution of its terms; the Crazyflie
#: firmware laws end in integer PWM counts, one count apart in single precision.
FLOAT_UNSUPPORTED = frozenset({"paper-literal", "paper-intended", "cf-pid", "cf-mellinger"})


def float_accurate(ctrl) -> bool:
    """Whether ``export-c`` claims the single-precision build of ``ctrl`` accurate (``--check`` tests it then)."""
    return ctrl.name not in FLOAT_UNSUPPORTED


@lru_cache(maxsize=1)
def _templates():
    """The file skeletons (``codegen/templates``): plain substitution, whitespace kept as written."""
    from jinja2 import Environment, PackageLoader, StrictUndefined

    return Environment(loader=PackageLoader("fxtquad.codegen", "templates"), autoescape=False,
                       undefined=StrictUndefined, keep_trailing_newline=True)


def _render(template: str, **values) -> str:
    return _templates().get_template(template).render(**values)


def _float_note(v: float) -> str:
    """A warning for a constant that single precision cannot hold (it becomes 0, subnormal or inf)."""
    import numpy as np

    with np.errstate(over="ignore", under="ignore"):
        f = float(np.float32(v))
    if v != 0.0 and (f == 0.0 or not math.isfinite(f) or abs(f) < 1.1754943508222875e-38):
        return f"  [NOT representable in the float build: {f!r}]"
    return ""


def c_identifier(name: str) -> str:
    """A controller name as a C identifier prefix: ``fxt-ibs`` -> ``fxt_ibs``."""
    s = re.sub(r"[^0-9a-zA-Z_]", "_", name).lower()
    return s if re.match(r"[a-z_]", s) else "c_" + s


def describe_params(ctrl: KernelController, vehicle) -> list[str]:
    """For each packed parameter, the gains field or vehicle quantity it carries.

    Found by perturbing each field and watching which entries of ``params`` change, so
    the names follow the packing whatever order the controller uses.
    """
    base = ctrl.params(vehicle)
    out = [""] * len(base)
    gains = getattr(ctrl, "gains", None)

    def mark(new, label):
        changed = [i for i, (a, b) in enumerate(zip(base, new)) if a != b]
        for i in changed:
            out[i] = out[i] or label

    def mark_vehicle(label, *variants):
        """Label what the first perturbed vehicle the law accepts moves (a law that derives its gains
        from the vehicle refuses one that cannot hover: then a gentler perturbation is tried)."""
        for make in variants:
            try:
                mark(ctrl.params(make()), label)
                return
            except (ValueError, InputError):
                continue

    if gains is not None:
        for fname, value in gains.model_dump().items():
            if isinstance(value, bool):
                new = not value
            elif isinstance(value, (int, float)):
                new = float(value) * 1.37 + 0.11
            else:
                continue
            c2 = copy.copy(ctrl)
            c2.gains = gains.model_copy(update={fname: new})
            mark(c2.params(vehicle), f"gains.{fname}")
    for fname in ("m", "Jx", "Jy", "Jz", "g", "l"):
        v = getattr(vehicle, fname)
        mark_vehicle(f"vehicle.{fname} [{_VEHICLE_UNITS[fname]}]",
                     *(lambda f=f: vehicle.model_copy(update={fname: f(v)})
                       for f in (lambda v: v * 1.37 + 0.11, lambda v: v * 1.01)))
    act = vehicle.actuators
    hover = vehicle.hover_force
    unset = {"force_min": 0.1 * hover, "force_max": 3.0 * hover, "time_constant": 0.0}
    for fname, unit in (("force_min", "N"), ("force_max", "N"), ("time_constant", "s")):
        v = getattr(act, fname)
        new = unset[fname] if v is None else v * 1.037 + 0.011 * (hover if unit == "N" else 1.0)
        mark_vehicle(f"vehicle.actuators.{fname} [{unit}]", lambda fname=fname, new=new: vehicle.with_actuators(
            **{fname: new}))
    # the moment gain is l or 1 by moment_model: switching the model (and l) moves it
    other = "physical" if vehicle.moment_model == "paper-eq6" else "paper-eq6"
    mark_vehicle("vehicle.moment_gain (eq. 6)",
                 lambda: vehicle.model_copy(update={"moment_model": other, "l": vehicle.l * 1.37 + 0.11}),
                 lambda: vehicle.model_copy(update={"moment_model": other}))
    return out


@dataclass(frozen=True)
class CExport:
    """The generated files of one controller.

    Attributes
    ----------
    name : str
        C prefix (``fxt_ibs``): files ``name.h``, ``name.c``; functions ``name_step`` ...
    nc : int
        Length of the controller state ``xc``.
    nx : int
        Length of ``x``: the eq. 7 state (12), then the plant measurements the law reads.
    measured : tuple of str
        Names of those measurements (``ax, ay, az``: the specific force).
    header, source, readme : str
        File contents.
    controller : str
        Registry name of the exported controller.
    state_names : tuple of str
        Names of the ``xc`` entries.
    """

    name: str
    nc: int
    header: str
    source: str
    readme: str
    controller: str
    state_names: tuple
    nx: int = 12
    measured: tuple = ()

    @property
    def files(self) -> dict:
        """File name -> contents."""
        return {f"{self.name}.h": self.header, f"{self.name}.c": self.source, "README.md": self.readme}


def generate(ctrl: KernelController, vehicle, name: str | None = None, vehicle_label: str = "",
             gains_label: str = "") -> CExport:
    """Generate the C of a built-in compiled controller with its gains and a vehicle model.

    Parameters
    ----------
    ctrl : KernelController
        The controller (its ``gains`` and ``kernel``).
    vehicle : Vehicle
        The nominal model whose constants are baked in.
    name : str, optional
        C prefix; default from the controller name (``fxt-ibs`` -> ``fxt_ibs``).
    vehicle_label, gains_label : str
        Where the vehicle and gains came from (written into the header comment).

    Returns
    -------
    CExport

    Raises
    ------
    UnsupportedError
        The kernel uses Python the translator does not cover.
    """
    from .. import __version__

    if not isinstance(ctrl, KernelController):
        raise UnsupportedError(f"controller {ctrl.name!r} is not a compiled controller (a kernel)")
    name = name or c_identifier(ctrl.name)
    up = name.upper()
    nc = ctrl.state_size
    recipe = init_recipe(ctrl)
    params = ctrl.params(vehicle)
    labels = describe_params(ctrl, vehicle)

    def param_names(i, ident):
        return (ident or f"P{i}"), labels[i]

    tr = Translator(name, params, param_names)
    step = tr.kernel(ctrl.kernel.py_func, f"{name}_step", nc)
    if ctrl.input_size != 12:  # the translator declares the eq. 7 state; a law reading measurements gets more
        step = dataclasses.replace(step, proto=step.proto.replace("const FQ_REAL x[12]",
                                                                  f"const FQ_REAL x[{ctrl.input_size}]", 1))
    t = tr.out
    digest = hashlib.sha256(("|".join(map(repr, map(float, params))) + ctrl.name).encode()).hexdigest()[:12]
    ncd = max(nc, 1)

    # ---- header ------------------------------------------------------------------------
    R = f"{name}_real"
    xc_p = f"const {R} xc[{up}_NC]" if nc else f"const {R} *xc"
    dxc_p = f"{R} dxc[{up}_NC]" if nc else f"{R} *dxc"
    xc0_p = f"{R} xc0[{up}_NC]" if nc else f"{R} *xc0"
    nx = ctrl.input_size
    state_rows = "\n".join(f" *     x[{i:2d}]  {n:<7s} [{_STATE_UNITS[n]}]" + (f" {_MEASURED_WHAT[n]}" if i >= 12 else "")
                           for i, n in enumerate(STATE_NAMES + tuple(ctrl.measured)))
    ref_rows = "\n".join(f" *     r[{s}]{' ' * (7 - len(s))}{q} [{u}]" for s, q, u in REF_LAYOUT)
    xc_rows = "\n".join(f" *     xc[{i:2d}] {n}" for i, n in enumerate(ctrl.state_names)) or " *     (none: NC = 0)"
    param_rows = "\n".join(f" *     g[{i:2d}] = {float(v)!r:<24s} {labels[i] or '(unnamed)'}{_float_note(v)}"
                           for i, v in enumerate(params))
    period_note = ("" if ctrl.period is None else
                   f"\n * Discretised for a control period of {ctrl.period!r} s (its implicit observer step):"
                   f"\n * call {name}_update with dt = {ctrl.period!r}, or export for your period.")
    header = _render("header.h.j2", name=name, up=up, R=R, nc=nc, ncd=ncd, nx=nx, controller=ctrl.name,
                     version=__version__, kernel=f"{ctrl.kernel.py_func.__module__}.{ctrl.kernel.py_func.__name__}",
                     kernel_name=ctrl.kernel.py_func.__name__, class_name=type(ctrl).__name__,
                     vehicle_label=vehicle_label or "custom", gains_label=gains_label or "defaults", digest=digest,
                     state_rows=state_rows, ref_rows=ref_rows, xc_rows=xc_rows, param_rows=param_rows,
                     xc_p=xc_p, dxc_p=dxc_p, xc0_p=xc0_p, period_note=period_note)

    # ---- source ------------------------------------------------------------------------
    macros_f = "\n".join(f"#define {m} {f}" for m, _, f in MATH_MACROS)
    macros_d = "\n".join(f"#define {m} {d}" for m, d, _ in MATH_MACROS)
    consts = "\n".join(f"static const FQ_REAL {c.name} = {real_literal(c.value)};  /* {c.what or f'g[{c.index}]'} */"
                       for c in sorted(t.constants.values(), key=lambda c: c.index))
    if t.param_array:
        consts += (f"\nstatic const FQ_REAL {t.param_array}[{len(params)}] = {{\n    "
                   + ",\n    ".join(real_literal(v) for v in params) + "\n};")
    helpers = "\n".join(f.text() for f in t.functions)
    if nc == 0:
        init_body = ["(void)x0;", "(void)r0;", "(void)xc0;"]
    else:
        init_body = []
        if recipe.passes:
            init_body += [f"{R} u[4];", f"{R} dxc[{nc}];", f"{R} aux[2];", "int k;"]
        init_body += ["int i;"]
        if not recipe.passes:
            init_body += ["(void)x0;", "(void)r0;"]
        init_body += [f"for (i = 0; i < {up}_NC; ++i) {{", "    xc0[i] = FQ_LIT(0.0);", "}"]
        if recipe.passes:
            init_body += [f"for (k = 0; k < {recipe.passes}; ++k) {{",
                          f"    {name}_step(FQ_LIT(0.0), x0, xc0, r0, u, dxc, aux);"]
            init_body += [f"    xc0[{i}] = aux[{j}];" for i, j in recipe.from_aux]
            init_body += [f"    xc0[{i}] = x0[{j}];" for i, j in recipe.from_state]
            init_body += [f"    xc0[{i}] = u[{j}];" for i, j in recipe.from_u]
            if recipe.relax:
                init_body += [f"    for (i = {recipe.relax[0]}; i < {recipe.relax[-1] + 1}; ++i) {{",
                              f"        xc0[i] = xc0[i] + ({real_literal(recipe.gain)} * dxc[i]);", "    }"]
            init_body += ["}"]
    init_body = ["    " + b for b in init_body]
    update = [f"    {R} dxc[{ncd}];",
              f"    {name}_step(t, x, s->xc, r, u, dxc, aux);"]
    if nc:
        update += ["    {", "        int i;", f"        for (i = 0; i < {up}_NC; ++i) {{",
                   "            s->xc[i] = s->xc[i] + dt * dxc[i];", "        }", "    }"]
    else:
        update.insert(1, "    (void)dt;")
    source = _render("source.c.j2", name=name, up=up, R=R, nx=nx, controller=ctrl.name,
                     kernel=f"{ctrl.kernel.py_func.__module__}.{ctrl.kernel.py_func.__name__}",
                     macros_f=macros_f, macros_d=macros_d, consts=consts, helpers=helpers, step=step.text(),
                     xc0_p=xc0_p, init_body="\n".join(init_body), update="\n".join(update))
    readme = _readme(name, up, ctrl, nc, vehicle_label, gains_label, __version__)
    return CExport(name=name, nc=nc, header=header, source=source, readme=readme, controller=ctrl.name,
                   state_names=tuple(ctrl.state_names), nx=nx, measured=tuple(ctrl.measured))


def _readme(name, up, ctrl, nc, vehicle_label, gains_label, version) -> str:
    period_note = ("" if ctrl.period is None else
                   f"\nIts implicit observer step is built for a control period of {ctrl.period!r} s "
                   f"(`fxo_period` of the gains): call `{name}_update` with exactly that `dt`.")
    if not float_accurate(ctrl):
        float_claim = ("the float build compiles but is not accurate for this law (its 1/v regularisation, "
                       "eps = 1e-6, is below single precision): use the double build")
    else:
        float_claim = (f"the float build within {FLOAT_RTOL:g} of each output's scale (max(|u|, RMS of u over "
                       "the cases)); its largest errors come from small errors far from the origin, where "
                       "float cannot resolve the position (4e-6 m at 50 m): keep positions near the origin")
    return _render("README.md.j2", name=name, up=up, controller=ctrl.name, nc=nc, version=version,
                   vehicle_label=vehicle_label or "custom", gains_label=gains_label or "defaults",
                   double_rtol=f"{DOUBLE_RTOL:g}", double_atol=f"{DOUBLE_ATOL:g}", float_claim=float_claim, period_note=period_note)
