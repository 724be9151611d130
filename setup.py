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
FLAGS = ["-std=c++17", "-O3", "-g0", "-Wno-deprecated-declarations",   # no -march=native: segfaults (docs/pinocchio.md)
         "-fno-math-errno", "-fno-trapping-math",   # sqrt and selects in SIMD lanes: errno and FP traps unused
         "-ffp-contract=off",   # no FMA contraction whatever the target: lemma3's two copies round alike
         "-Wno-ignored-attributes"]   # Eigen's headers turn it off, which g++ 12 forgets through a precompiled header
UNITS = [   # the translation units, longest to compile first (CPU s without the precompiled header: 56, 44, 41, 34,
    # 33, 28, 18, 15, 9), so that two cores finish them together
    "coop_pin/planner_knot", "coop_pin/derivatives", "coop_pin/gauss", "binding", "coop_pin/lemma3", "coop_pin/step",
    "coop_pin/position_impedance", "coop_pin/arm_terms", "coop_pin/coordinator",
]
UNIT_SOURCES = [f"src/cpp/{unit}.cpp" for unit in UNITS]
ROOT = Path(__file__).resolve().parent
PRECOMPILED = ROOT / "src/cpp/pinocchio_headers.hpp"   # parsed once for all units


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
        depends=[str(f.relative_to(ROOT)) for f in sorted(ROOT.glob("src/cpp/**/*")) if f.suffix in (".hpp", ".inc")],
        include_dirs=["src/cpp", cmeel_path("pin", "include"), cmeel_path("cmeel-eigen", "include/eigen3"),
                      numpy.get_include()],
        define_macros=DEFINES,
        library_dirs=[lib],
        libraries=["pinocchio_default", f"boost_python{sys.version_info.major}{sys.version_info.minor}", "eigenpy"],
        runtime_library_dirs=["$ORIGIN/../../cmeel.prefix/lib", target_lib],
        extra_compile_args=FLAGS,
        language="c++",
    )


def precompile_headers(compiler, build_temp: str, macros, include_dirs, extra_postargs) -> list[str]:
    """Compile PRECOMPILED into ``<build_temp>/pch/`` with the units' own command line (a
    precompiled header is used only where the flags and macros match) and return the flags that
    put it before every unit; ``[]`` (each unit parses the headers itself) for a compiler that
    is not Unix-like or refuses, as one other than g++ may."""
    from setuptools._distutils.ccompiler import gen_preprocess_options

    if compiler.compiler_type != "unix":
        return []
    folder = Path(build_temp, "pch")
    folder.mkdir(parents=True, exist_ok=True)
    header = folder / PRECOMPILED.name
    header.write_text(PRECOMPILED.read_text())                 # g++ looks for <header>.gch beside it
    try:
        _, macros, include_dirs = compiler._fix_compile_args(None, macros, include_dirs)   # as compile() does
        cxx = getattr(compiler, "compiler_so_cxx", compiler.compiler_so)                    # what compiles .cpp
        run = getattr(compiler, "call", compiler.spawn)                                     # spawn in older setuptools
        run([*cxx, "-x", "c++-header", *gen_preprocess_options(macros, include_dirs), str(PRECOMPILED),
             "-o", f"{header}.gch", *extra_postargs])
    except Exception as error:   # the header only saves time: whatever fails (the compiler, or setuptools'
        # private _fix_compile_args / compiler_so in another setuptools), every unit is built the plain way
        print(f"setup.py: no precompiled header ({error}); every unit parses the headers itself")
        return []
    return ["-include", str(header), "-Winvalid-pch"]


class ParallelBuildExt(build_ext):
    """``build_ext`` that compiles the sources of one extension in parallel (one per core), longest
    first: the first unit parses the Pinocchio headers itself while another core precompiles them
    (precompile_headers) for all the others. Each unit takes 10-50 s of CPU, so two cores about
    halve the install time."""

    def build_extension(self, ext):
        compile_one = self.compiler.compile

        def parallel_compile(sources, *args, **kwargs):
            rank = {src: i for i, src in enumerate(UNIT_SOURCES)}    # setuptools sorted them by name
            first, *rest = sorted(sources, key=lambda src: rank.get(src, len(rank)))
            postargs = list(kwargs.pop("extra_postargs", None) or [])
            with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
                pch = pool.submit(precompile_headers, self.compiler, self.build_temp, kwargs.get("macros"),
                                  kwargs.get("include_dirs"), postargs)
                parts = {first: pool.submit(compile_one, [first], *args, extra_postargs=postargs, **kwargs)}
                with_pch = postargs + pch.result()
                parts.update({s: pool.submit(compile_one, [s], *args, extra_postargs=with_pch, **kwargs) for s in rest})
            return [obj for s in sources for obj in parts[s].result()]

        self.compiler.compile = parallel_compile
        try:
            super().build_extension(ext)
        finally:
            self.compiler.compile = compile_one


setup(ext_modules=[core_extension()], cmdclass={"build_ext": ParallelBuildExt})
