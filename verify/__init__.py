"""Symbolic verification of the model (``vscmg verify``, docs/verification.md).

Check 1 (balanced-limit reductions, the seed's equations term by term): :mod:`.reductions` with
:mod:`.seed_terms`; checks 2-5 (back-substitution, the mass matrix, power and momentum balance, Kane's
method): :mod:`.checks` with :mod:`.kane`. :func:`.runner.run` runs them all.
"""
