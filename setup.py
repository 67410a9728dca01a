"""Build script: the native extension, and engine/ installed as the package `penwalk`.

Everything else lives in pyproject.toml.  PENWALK_PUREPYTHON=1 skips the extension
(the pure-Python reference decoder then serves); PENWALK_ANNOTATE=1 writes Cython's
annotated HTML next to the sources so the reader path can be checked for Python calls.
"""

import glob
import os

from setuptools import find_packages, setup

PACKAGES = ["penwalk"] + ["penwalk." + p for p in find_packages("engine")]


def extensions():
    """The `penwalk._intuos` extension, unless the pure-Python build was asked for."""
    if os.environ.get("PENWALK_PUREPYTHON") == "1" or not os.path.exists("ext/_intuos.pyx"):
        return []
    import numpy
    from Cython.Build import cythonize
    from setuptools import Extension

    ext = Extension(
        "penwalk._intuos",
        sources=["ext/_intuos.pyx", "ext/parse_intuos.c", "ext/reader.c", "ext/hidrecord.c",
                 "ext/bench_producer.c"],
        # Headers and the .pxd: rebuild when they change, and ship them in the sdist.
        depends=sorted(glob.glob("ext/*.h")) + ["ext/intuos.pxd", "ext/_intuos.pyx"],
        include_dirs=["ext", numpy.get_include()],
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
        extra_compile_args=["-O3", "-std=gnu11", "-Wall", "-Wextra", "-Wno-unused-function"],
        libraries=["pthread"],
    )
    return cythonize(
        [ext],
        include_path=["ext"],
        compiler_directives={"language_level": "3", "embedsignature": True, "boundscheck": False, "wraparound": False},
        annotate=os.environ.get("PENWALK_ANNOTATE") == "1",
    )


setup(packages=PACKAGES, package_dir={"penwalk": "engine"}, ext_modules=extensions())
