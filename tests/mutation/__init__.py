"""Mutation testing of the core (`make mutate`, issue 11).

Two parts, both run in temporary copies of the tree (the checkout is never touched):

- :mod:`tests.mutation.mutmut_run`: mutmut 3 over each core Python module, with only that
  module's own test files (:data:`tests.mutation.plan.MODULES`);
- :mod:`tests.mutation.hand`: hand-written mutations of what mutmut cannot reach, the C
  runtime and the inputs of the generated code (each followed by a regeneration).

Surviving mutants are either killed by a test or listed, with the reason they cannot be
killed, in ``tests/mutation/equivalent.md``. ``python -m tests.mutation --help``.
"""
