"""Experiments: the paper's section 5 reproduced (:mod:`.reproduce`), timing, report.md."""
