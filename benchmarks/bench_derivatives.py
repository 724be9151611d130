"""Values and exact derivatives of the Gauss dynamics against Pinocchio's constrained-dynamics derivatives.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_derivatives.py [--quick] [--out benchmarks/results/bench_derivatives.json]

Side by side in one run, on the dual-Panda beam (robots/dual_panda_beam.toml) and N = 3, 8
Pandas on a ring (bench_dynamics.panda_ring), at one consistent state:

- ``system.dynamics_derivatives(q, v, tau)``: the public call, values and the nine partials;
- the bare kernel call ``GaussKernel.derivatives`` (where the extension is built) and the Python
  reference (``with coop_pin.reference("derivatives")``);
- ``system.constrained_dynamics(q, v, tau)``: the values alone (the compiled Gauss call where built);
- ``pin.constraintDynamics`` and ``pin.computeConstraintDynamicsDerivatives`` on the same chain
  (arms + free-flyer object, one LOCAL CONTACT_6D constraint per grasp), called from Python,
  alone and as the pair. Target: public derivatives / pair <= 0.5;
- in C++, the same pair and the bare ``coop_pin::gaussDerivatives``, each in a loop of its own
  (benchmarks/cpp/constraint_pair.cpp, built on first use with the extension's flags from
  setup.py into a temporary folder, reused while its sources are unchanged; where the extension
  is built). Target: kernel / pair <= 0.5.

CPU time of this process (``time.process_time``), medians of interleaved repeats; ratios are of
medians. Written atomically as JSON with the machine.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402  (BLAS threads must be fixed before numpy loads)
import hashlib  # noqa: E402
import importlib.util  # noqa: E402
import runpy  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402
from unittest import mock  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling benchmarks' chains and helpers
import coop_pin  # noqa: E402
from bench_compiled import medians, random_state  # noqa: E402
from bench_dynamics import machine, panda_ring, write_json_atomic  # noqa: E402
from coop_pin import kernels  # noqa: E402
from coop_pin.dynamics import compiled, load_scenario, stack_for  # noqa: E402
from coop_pin.dynamics.pinocchio_ref import chain_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.5           # public call / the pair from Python; bare kernel / the pair in C++
CPP_SOURCES = [ROOT / "benchmarks" / "cpp" / "constraint_pair.cpp", ROOT / "src" / "cpp" / "coop_pin" / "gauss.cpp",
               ROOT / "src" / "cpp" / "coop_pin" / "derivatives.cpp"]


def cpp_timers():
    """The module ``_bench_pair`` of benchmarks/cpp/constraint_pair.cpp, built with setup.py's
    extension settings (its ``core_extension()``: defines, flags, include and library dirs) in
    ``$TMPDIR/coop_pin_bench_pair_<hash of the sources>``; reused while no source changes."""
    with mock.patch("setuptools.setup"):
        build = runpy.run_path(str(ROOT / "setup.py"))
    core = build["core_extension"]()
    headers = sorted((ROOT / "src" / "cpp" / "coop_pin").glob("*.hpp"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in CPP_SOURCES + headers)
                            + repr((core.define_macros, core.extra_compile_args)).encode()).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"coop_pin_bench_pair_{digest}"
    built = sorted(out.glob("_bench_pair*.so"))
    if not built:
        from setuptools import Distribution, Extension
        ext = Extension("_bench_pair", sources=[str(p) for p in CPP_SOURCES],
                        include_dirs=[str(ROOT / d) if not Path(d).is_absolute() else d for d in core.include_dirs],
                        define_macros=core.define_macros, library_dirs=core.library_dirs, libraries=core.libraries,
                        runtime_library_dirs=core.runtime_library_dirs, extra_compile_args=core.extra_compile_args,
                        language="c++")
        dist = Distribution({"ext_modules": [ext], "cmdclass": {"build_ext": build["ParallelBuildExt"]}})
        cmd = dist.get_command_obj("build_ext")
        cmd.build_lib, cmd.build_temp = str(out), str(out / "temp")
        print(f"building {out} (C++ timing loops, a few minutes)", flush=True)
        dist.run_command("build_ext")
        built = sorted(out.glob("_bench_pair*.so"))
    spec = importlib.util.spec_from_file_location("_bench_pair", built[0])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pinocchio_calls(system, q, v, tau):
    """``constraintDynamics`` alone and followed by ``computeConstraintDynamicsDerivatives``, on the
    pinocchio method's chain at the same state (object pose and twist from arm 1)."""
    ch = chain_for(system)
    n, f1 = ch.n, ch.ee_frames[0]
    qc, vc, tc = np.zeros(ch.model.nq), np.zeros(ch.model.nv), np.zeros(ch.model.nv)
    qc[:n], vc[:n], tc[:n] = np.concatenate(q), np.concatenate(v), np.concatenate(tau)
    pin.forwardKinematics(ch.model, ch.data, qc, vc)
    qc[n:] = pin.SE3ToXYZQUAT(system.object_pose(q))
    vc[n:] = ch.grasp0.act(pin.getFrameVelocity(ch.model, ch.data, f1, pin.ReferenceFrame.LOCAL)).vector
    args = (ch.model, ch.data, qc, vc, tc, ch.cmodels, ch.cdatas, ch.settings)

    def dynamics():
        pin.constraintDynamics(*args)

    def pair():
        pin.constraintDynamics(*args)
        pin.computeConstraintDynamicsDerivatives(ch.model, ch.data, ch.cmodels, ch.cdatas, ch.settings)

    return dynamics, pair, args


def cpp_medians(timers, system, pair_args, Q, V, T, repeats, number):
    """Median CPU us per call of the pair and of the bare kernel in C++, repeats interleaved."""
    model, _, qc, vc, tc, cmodels, _, settings = pair_args
    stack = stack_for(system)
    chain = (stack.model, list(stack.ee_frames), int(stack.object_frame), list(stack.nv),
             np.vstack([g.homogeneous for g in system.grasps]), float(system.object.mass),
             np.asarray(system.object.inertia, float), np.asarray(system.gravity, float),
             np.asarray(stack.singular_tol, float))
    samples = {"cpp_pair": [], "cpp_kernel": []}
    for _ in range(repeats):
        samples["cpp_pair"].append(timers.pair_us(model, cmodels, qc, vc, tc, settings.mu, settings.absolute_accuracy,
                                                  settings.max_iter, number))
        samples["cpp_kernel"].append(timers.kernel_us(*chain, Q, V, T, number))
    return {k: float(np.median(x)) for k, x in samples.items()}


def bench(name, system, repeats, number, timers):
    q, v, tau = random_state(system)
    dynamics, pair, pair_args = pinocchio_calls(system, q, v, tau)
    fns = {"derivatives": (lambda: system.dynamics_derivatives(q, v, tau), 1),
           "python_reference": (lambda: reference_derivatives(system, q, v, tau), 1),
           "gauss": (lambda: system.constrained_dynamics(q, v, tau), 1),
           "constraintDynamics": (dynamics, 1),
           "constraintDynamics+derivatives": (pair, 1)}
    Q, V, T = (np.concatenate(x) for x in (q, v, tau))
    if kernels.compiled("derivatives"):
        kernel = compiled.kernel_for(system, stack_for(system))
        fns["kernel"] = (lambda: kernel.derivatives(Q, V, T, 0.0, 0.0, False, None), 1)
    us = medians(fns, repeats, number)
    if timers is not None:
        us.update(cpp_medians(timers, system, pair_args, Q, V, T, repeats, number))
    ratio = us["derivatives"] / us["constraintDynamics+derivatives"]
    print(f"  {name}: " + ", ".join(f"{k} {x:.1f} us" for k, x in us.items()) + f"; ratio {ratio:.2f}", flush=True)
    row = {"system": name, "N": system.N, "nv": sum(a.nv for a in system.arms), "us": us,
           "derivatives/pair": ratio, "target": TARGET, "met": ratio <= TARGET}
    if "kernel" in us:
        row["kernel/pair"] = us["kernel"] / us["constraintDynamics+derivatives"]
    if "cpp_kernel" in us:
        row["cpp kernel/pair"] = us["cpp_kernel"] / us["cpp_pair"]
        row["cpp met"] = row["cpp kernel/pair"] <= TARGET
    return row


def reference_derivatives(system, q, v, tau):
    with coop_pin.reference("derivatives"):
        return system.dynamics_derivatives(q, v, tau)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repeats (a smoke run, not for the docs)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bench_derivatives.json")
    args = parser.parse_args(argv)
    repeats, number = (3, 5) if args.quick else (15, 40)
    print(f"kernels: {dict((k, p.compiled) for k, p in kernels.status().items())}", flush=True)
    systems = [("dual_panda_beam", load_scenario("dual_panda_beam")), ("panda_ring_3", panda_ring(3)),
               ("panda_ring_8", panda_ring(8))]
    timers = cpp_timers() if kernels.compiled("derivatives") else None
    rows = [bench(name, system, repeats, number, timers) for name, system in systems]
    write_json_atomic(args.out, {"machine": machine(), "repeats": repeats, "number": number,
                                 "derivatives_compiled": kernels.compiled("derivatives"), "rows": rows})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
