"""What pynet's tests and benchmarks check the core against; not part of the
simulator itself.

:mod:`pynet.testing.reference` is an independent numpy model of the net's
right-hand side, energies and powers, written from the equations and not
from the Fortran. It is installed with the package (not kept under
``tests/``) because the benchmarks in ``bench/`` and ``studies/`` run against
the installed package and use it too: the numpy speed ratio of
``bench/bench_core.py`` and the scipy peers of ``bench/work_precision.py``.
"""
