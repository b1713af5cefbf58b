"""Experiments: the sections of ``fxtquad reproduce`` (:mod:`.registry`, contract in :mod:`.base`),
the paper's section 5 (:mod:`.paper`), "Beyond the paper", timing; the driver is :mod:`.reproduce`."""
