"""Both generators behind one call: make_demonstrations / generate with generator=..."""

import numpy as np
import pytest

from robots.imitation.synthetic import GENERATORS, Generated, generate, make_demonstrations
from robots.sim.crowd_demos import CLASSES, accuracy_ceiling, crowd_demonstrations


def test_procedural_generator_is_the_simulated_crowd():
    grids, classes, parts = make_demonstrations(12, random_state=3, generator="procedural")
    crowd = crowd_demonstrations(12, random_state=3)
    np.testing.assert_array_equal(grids, crowd.grids)
    np.testing.assert_array_equal(classes, crowd.classes)
    np.testing.assert_array_equal(parts, crowd.parts)
    out = generate(12, random_state=3, generator="procedural", spam_rate=0.0)
    assert isinstance(out, Generated) and not any(k.startswith("<spam>") for k in out.oracle)
    partial = generate(12, random_state=3, generator="procedural", specified="partial")
    assert np.any(partial.parts != parts)


def test_simple_generator_keeps_its_data_and_now_tells_what_generated_it():
    grids, classes, parts = make_demonstrations(20, random_state=4)
    out = generate(20, random_state=4)
    for a, b in zip((grids, classes, parts), out[:3], strict=True):
        np.testing.assert_array_equal(a, b)
    assert out.oracle.shape == (180,)
    honest = np.array([not k.startswith("<spam>") for k in out.oracle])
    assert np.all(np.char.partition(out.oracle[honest], "|")[:, 0] == classes[honest])
    ceiling = accuracy_ceiling(classes, parts, out.oracle)
    assert ceiling["all four"] < 1.0  # its synonym noise caps "all four"
    clean = generate(20, random_state=4, spam_rate=0.0)
    assert accuracy_ceiling(clean.classes, clean.parts, clean.oracle)["class"] == 1.0


def test_generator_arguments():
    assert GENERATORS == ("simple", "procedural")
    with pytest.raises(ValueError):
        generate(5, generator="fancy")
    with pytest.raises(ValueError):
        generate(5, specified="partial")  # the simple generator has no free text
    assert set(make_demonstrations(3, random_state=0, generator="procedural")[1]) == set(CLASSES)
