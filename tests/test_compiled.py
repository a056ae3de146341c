"""The plant compiled to native code (sims.plants.compiled) computes what CasADi's VM does."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import sims.plants.compiled as compiled_module
from formctl.params import QuadrotorParams
from sims.plants.airframe import PlantSettings
from sims.plants.plant import COMPILE_FROM, Plant

pytestmark = pytest.mark.skipif(
    compiled_module.compiler() is None, reason="no C compiler on this machine (cc, gcc, $CC)"
)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMCTL_CACHE", str(tmp_path))
    return tmp_path


@pytest.mark.slow
@pytest.mark.parametrize(
    "truth",
    [None, PlantSettings(drag=(0.1, 0.1, 0.2), mass_scale=1.1, motor_time_constant=0.03)],
    ids=["design model", "drag, heavier, motor lag"],
)
def test_native_plant_is_the_virtual_machine_bit_for_bit(cache, truth):
    rng = np.random.default_rng(7)
    p = QuadrotorParams()
    n = 5
    vm, native = (Plant(p, n, native=flag, truth=truth) for flag in (False, True))
    assert list(cache.glob("*.so")), "nothing was compiled"
    for _ in range(3):
        x = rng.standard_normal((n, 12)) * 0.3
        u = np.tile([p.hover_thrust, 0, 0, 0.0], (n, 1)) + rng.standard_normal((n, 4)) * 0.05
        wind = rng.standard_normal((n, 3)) if truth is not None else None
        assert np.array_equal(vm.step(x, u, wind), native.step(x, u, wind))
        assert np.array_equal(vm.applied_controls, native.applied_controls)


def test_a_compiled_function_is_taken_from_the_cache(cache, monkeypatch):
    p = QuadrotorParams(m=1.7)  # a model no other test compiled in this process
    Plant(p, 2, native=True)
    (library,) = cache.glob("*.so")

    def refuse(*args, **kwargs):
        raise AssertionError("compiled again instead of loading the cached library")

    monkeypatch.setattr(subprocess, "run", refuse)
    from sims.plants.integrator import vehicles_function

    vehicles_function.cache_clear()
    Plant(p, 3, native=True)  # another size: mapped anew, the library reused
    assert list(cache.glob("*.so")) == [library]


def test_without_a_compiler_the_plant_stays_in_the_vm(cache, monkeypatch):
    monkeypatch.setattr(compiled_module, "compiler", lambda: None)
    from sims.plants.integrator import vehicles_function

    vehicles_function.cache_clear()
    plant = Plant(QuadrotorParams(m=1.9), 2, native=True)
    assert not list(cache.glob("*.so"))
    x = np.zeros((2, 12))
    u = np.tile([plant.params.hover_thrust, 0.0, 0.0, 0.0], (2, 1))
    assert np.all(plant.step(x, u) == 0.0)


@pytest.mark.slow
def test_large_formations_are_compiled_by_default(cache):
    assert COMPILE_FROM > 4  # the paper's four vehicles stay in the VM
    Plant(QuadrotorParams(m=1.3), COMPILE_FROM)
    assert list(cache.glob("*.so"))


def test_native_must_be_a_bool():
    with pytest.raises(TypeError, match="native must be a bool or None, got str"):
        Plant(n_vehicles=2, native="yes")
