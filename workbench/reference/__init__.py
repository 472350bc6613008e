"""Independent reference solutions that the tests and notebooks compare against.

Nothing here calls the CVXPY problems of the workbench: each reference is computed a
second way (closed-form linear algebra, matrix exponentials, quadrature), so that an
agreement between the two is evidence, not an echo.
"""
