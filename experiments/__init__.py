"""Experiment scripts: one per table or figure of the papers, each runnable as a module.

    python -m experiments.NAME --out runs/NAME [--seed S] [--quick]

(or ``python -m experiments.NAME``). Every script takes the same ``--out`` (the
folder it writes its tables and figures to), ``--seed`` and ``--quick`` (a smoke
run small enough for CI); what they share lives in :mod:`experiments.common`.
"""
