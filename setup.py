"""Only the optional compiled regressor kernel is declared here; everything else is in pyproject.toml.

``optional=True``: with no C compiler the install goes on and the regressor
uses its numpy code (docs/benchmarks.md).  The kernel uses only CPython's
stable ABI (>= 3.11) and no numpy headers, so it does not depend on the numpy
version it runs with.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "dynid_env.model._regressor_kernel",
            sources=["dynid_env/model/_regressor_kernel.c"],
            depends=["dynid_env/model/_regressor_kernel_body.h", "dynid_env/model/_regressor_kernel_info.h",
                     "dynid_env/model/_regressor_kernel_adjoint.h"],
            optional=True,
            py_limited_api=True,
        )
    ],
    # one wheel for every CPython >= 3.11 (abi3)
    options={"bdist_wheel": {"py_limited_api": "cp311"}},
)
