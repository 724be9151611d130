"""coop_pin's errors cross process boundaries intact: a pool worker's error reaches its parent
with its class, message and fields (each subclass's constructor takes other arguments than the
message, which plain exception pickling would pass it)."""

import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from coop_pin.model import errors

EXAMPLES = [   # one instance of every error class, built through its own constructor
    errors.InputError("dt", -1.0, "a finite number > 0 s"),
    errors.ScenarioError("scene.toml", "arms[1].grasp", "expected a table", value=3, closest="arms[1].grip"),
    errors.FileFormatError("run.npz", "no 'q' array", "a coop_pin trajectory"),
    errors.MeshError("part.stl", "not closed", "12 open edges"),
    errors.SingularPoseError("panda", 1e-9, 1e-6),
    errors.UnreachableGraspError(1, "xarm7", 0.03, 1e-6),
    errors.UnreachableTaskError("lift", 1.6, np.array([0.5, 0.0, 0.9]), 2, "xarm7", 1e-6, residual=0.02),
    errors.DriftError(0.7, 0.02, 1e-3, arm=1),
    errors.ConvergenceError("box-fddp", 300, 0.4, 1e-9, False, saved="plan.npz"),
    errors.ServerStartError(None, "", 10.0),
    errors.ModelMismatchError("ddq", 1e-3, 1e-8),
]


def error_classes(cls=errors.CoopPinError):
    for sub in cls.__subclasses__():
        yield sub
        yield from error_classes(sub)


def same(a, b) -> bool:
    """Same class, message and fields (arrays compared by value)."""
    if type(a) is not type(b) or str(a) != str(b) or a.__dict__.keys() != b.__dict__.keys():
        return False
    return all(np.array_equal(a.__dict__[k], b.__dict__[k]) if isinstance(a.__dict__[k], np.ndarray)
               else a.__dict__[k] == b.__dict__[k] for k in a.__dict__)


def test_every_error_class_has_an_example():
    assert {type(e) for e in EXAMPLES} == set(error_classes())


@pytest.mark.parametrize("error", EXAMPLES, ids=lambda e: type(e).__name__)
def test_an_error_pickles_with_its_message_and_fields(error):
    copy = pickle.loads(pickle.dumps(error))
    assert same(copy, error)
    assert copy.__dict__, "the fields were not carried"


def raise_in_worker(index: int):
    raise EXAMPLES[index]


def test_a_pool_workers_error_reaches_the_parent_whole():
    with ProcessPoolExecutor(max_workers=1) as pool:
        with pytest.raises(errors.UnreachableTaskError) as caught:
            pool.submit(raise_in_worker, 6).result(timeout=60)
    assert same(caught.value, EXAMPLES[6])
