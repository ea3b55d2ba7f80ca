"""The compiled hot path: numba plumbing (``jit``: deferred decorators; ``aot``: the ahead-of-time modules),
the TSK and Mamdani kernels (``fastpath``) and one compiled control period of the cascade (``fused``).

Empty on purpose: importing the package must not start numba.
"""
