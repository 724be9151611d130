"""Build of coop_pin's compiled core, ``coop_pin.kernels._kernels``, against the ``pin`` wheel.

Everything else of the build is declared in pyproject.toml. The headers and libraries come
from the build environment's ``pin`` (``cmeel.prefix`` in its site-packages: Pinocchio,
Boost, eigenpy) and ``cmeel-eigen``; the extension finds the *installed* ``pin``'s
libraries at run time through an rpath relative to site-packages (wheel installs) and the
target environment's site-packages (editable installs), and ``pin`` is pinned ``==`` one
version at build and run time (pyproject.toml). See docs/compiled.md.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

DEFINES = [  # what Pinocchio's CMake targets carry (docs/compiled.md#build); the MPL sizes are needed by boost::variant
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None), ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"), ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
]
FLAGS = ["-std=c++17", "-O3", "-g0", "-Wno-deprecated-declarations"]   # no -march=native: segfaults (docs/pinocchio.md)
UNITS = [   # the translation units, longest to compile first (measured: 92, 56, 44, 34, 33, 28, 18, 15, 9 s), so
    # that two cores finish them together
    "coop_pin/gauss", "coop_pin/planner_knot", "coop_pin/derivatives", "binding", "coop_pin/lemma3", "coop_pin/step",
    "coop_pin/position_impedance", "coop_pin/arm_terms", "coop_pin/coordinator",
]
UNIT_SOURCES = [f"src/cpp/{unit}.cpp" for unit in UNITS]


def cmeel_path(dist: str, path: str) -> str:
    """``site-packages/cmeel.prefix/<path>`` as installed by the distribution ``dist`` in the build environment."""
    return str(Path(metadata.distribution(dist).locate_file(f"cmeel.prefix/{path}")))


def core_extension() -> Extension:
    import numpy

    lib = cmeel_path("pin", "lib")
    target_lib = str(Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "lib")
    return Extension(
        "coop_pin.kernels._kernels",
        sources=UNIT_SOURCES,
        include_dirs=["src/cpp", cmeel_path("pin", "include"), cmeel_path("cmeel-eigen", "include/eigen3"),
                      numpy.get_include()],
        define_macros=DEFINES,
        library_dirs=[lib],
        libraries=["pinocchio_default", f"boost_python{sys.version_info.major}{sys.version_info.minor}", "eigenpy"],
        runtime_library_dirs=["$ORIGIN/../../cmeel.prefix/lib", target_lib],
        extra_compile_args=FLAGS,
        language="c++",
    )


class ParallelBuildExt(build_ext):
    """``build_ext`` that compiles the sources of one extension in parallel (one per core):
    each translation unit takes about a minute, so two cores halve the install time."""

    def build_extension(self, ext):
        compile_one = self.compiler.compile

        def parallel_compile(sources, *args, **kwargs):
            rank = {src: i for i, src in enumerate(UNIT_SOURCES)}    # setuptools sorted them by name
            longest_first = sorted(sources, key=lambda src: rank.get(src, len(rank)))
            with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
                parts = dict(zip(longest_first, pool.map(lambda s: compile_one([s], *args, **kwargs), longest_first)))
            return [obj for s in sources for obj in parts[s]]

        self.compiler.compile = parallel_compile
        try:
            super().build_extension(ext)
        finally:
            self.compiler.compile = compile_one


setup(ext_modules=[core_extension()], cmdclass={"build_ext": ParallelBuildExt})
