"""Compare the machine code of controller kernels between two source trees.

A refactoring that must not cost speed (a law moved into a helper that several kernels
inline) is best checked where timing noise cannot blur it: in the instructions. Run once per
tree, then compare::

    PYTHONPATH=/path/to/old/src python benchmarks/kernel_asm.py dump old.json fxt-ibs fxt-ibs-sat
    PYTHONPATH=/path/to/new/src python benchmarks/kernel_asm.py dump new.json fxt-ibs fxt-ibs-sat
    python benchmarks/kernel_asm.py compare old.json new.json

Each kernel is compiled afresh (no disk cache) with the engine's signature and options; the
assembly is normalised (comments, directives, label numbers and mangled names dropped) so two
builds of the same code compare equal. ``compare`` prints, per kernel, "identical" or the
number of differing lines.
"""

from __future__ import annotations

import difflib
import json
import re
import sys


def dump(path: str, names) -> None:
    from numba import njit

    from fxtquad._jit import CONTROLLER_SIG, OPTIONS
    from fxtquad.control import make_controller

    opts = {k: v for k, v in OPTIONS.items() if k != "cache"}
    out = {}
    for name in names:
        fn = make_controller(name).kernel.py_func
        d = njit(CONTROLLER_SIG, _nrt=False, **opts)(fn)
        lines = []
        for ln in d.inspect_asm(d.signatures[0]).splitlines():
            ln = ln.split("#")[0].rstrip()
            s = ln.strip()
            if not s or (s.startswith(".") and not s.startswith(".LBB")):
                continue
            ln = re.sub(r"_ZN[\w$.]+", "SYM", ln)
            ln = re.sub(r"\.LBB\d+_\d+", "LBB", ln)
            ln = re.sub(r"\.LCPI\d+_\d+", "LCPI", ln)
            lines.append(ln)
        out[name] = lines
    with open(path, "w") as fh:
        json.dump(out, fh)
    print({n: len(v) for n, v in out.items()})


def compare(old: str, new: str) -> None:
    with open(old) as fh:
        a = json.load(fh)
    with open(new) as fh:
        b = json.load(fh)
    for name in a:
        if name not in b:
            print(f"{name:<18} missing in {new}")
            continue
        if a[name] == b[name]:
            print(f"{name:<18} identical ({len(a[name])} instructions and labels)")
            continue
        changed = sum(1 for ln in difflib.unified_diff(a[name], b[name], n=0, lineterm="")
                      if ln[:1] in "+-" and ln[:3] not in ("+++", "---"))
        print(f"{name:<18} differs: {changed} lines ({len(a[name])} -> {len(b[name])})")


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "dump":
        dump(sys.argv[2], sys.argv[3:])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        print(__doc__)
        sys.exit(2)
