"""oscbudget is imported before any test module imports numpy, so that the test process takes
the one instruction path oscbudget asks for (oscbudget._one_instruction_path): the stored
digests hold on every x86-64 machine with AVX2."""

import oscbudget  # noqa: F401
