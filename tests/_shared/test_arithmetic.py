"""photolattice.pin_arithmetic: NumPy's AVX2 loops and OpenBLAS's Haswell kernels, asked for
before NumPy loads; and the command line asks for them first thing."""

import json
import os
import subprocess
import sys

import pytest

from photolattice import numpy_simd, pin_arithmetic
from photolattice._shared import arithmetic

X86 = dict(loaded={}, machine="x86_64", cpu_flags={"avx2", "fma", "avx512f"}, numpy_version=(2, 4))


def test_an_x86_machine_with_avx2_gets_both_variables():
    env = {}
    result = pin_arithmetic(env, **X86)
    assert result["pinned"] and result["reason"] == ""
    assert env == {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Haswell"}
    assert result["set"] == env


def test_a_variable_the_user_set_is_left_and_said():
    env = {"NPY_DISABLE_CPU_FEATURES": "", "OPENBLAS_CORETYPE": "Haswell"}
    result = pin_arithmetic(env, **X86)
    assert env == {"NPY_DISABLE_CPU_FEATURES": "", "OPENBLAS_CORETYPE": "Haswell"}
    assert not result["pinned"] and result["set"] == {}
    assert "NPY_DISABLE_CPU_FEATURES=''" in result["reason"]
    # Already as asked: pinned, nothing set.
    env = {"NPY_DISABLE_CPU_FEATURES": arithmetic.NUMPY_AVX512_TARGETS, "OPENBLAS_CORETYPE": "Haswell"}
    assert pin_arithmetic(env, **X86) == {"pinned": True, "set": {}, "reason": ""}


@pytest.mark.parametrize("change, reason", [
    ({"loaded": {"numpy": object()}}, "NumPy was imported before"),
    ({"machine": "aarch64"}, "not an x86-64 machine"),
    ({"cpu_flags": {"sse4_2", "avx"}}, "no AVX2 and FMA"),
    ({"cpu_flags": set()}, "no AVX2 and FMA"),
    ({"numpy_version": (2, 3)}, "names its dispatch targets otherwise"),
])
def test_nothing_is_set_where_it_cannot_hold(change, reason):
    env = {}
    result = pin_arithmetic(env, **{**X86, **change})
    assert env == {} and result["set"] == {} and not result["pinned"]
    assert reason in result["reason"]


def test_the_module_loads_no_numpy():
    code = ("import sys; import photolattice; import photolattice._shared.arithmetic; "
            "print('numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _cli_simd(env):
    code = ("import json, photolattice_cli, photolattice; "
            "print(json.dumps([photolattice_cli.ARITHMETIC, photolattice.numpy_simd()]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout)


def test_the_command_line_takes_numpys_avx2_loops_where_the_cpu_has_more():
    if "avx512f" not in arithmetic._cpu_flags() or numpy_simd() is None:
        pytest.skip("this CPU has no AVX-512 (or NumPy does not say which loops it took)")
    if arithmetic._numpy_version() < arithmetic.NUMPY_TARGET_NAMES_SINCE:
        pytest.skip("NumPy before 2.4 names its targets otherwise")
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    result, simd = _cli_simd(env)
    assert result["pinned"], result
    assert "X86_V4" not in simd and "X86_V3" in simd
    # The user's own choice wins: an empty variable keeps every loop.
    result, simd = _cli_simd({**env, "NPY_DISABLE_CPU_FEATURES": ""})
    assert not result["pinned"] and "X86_V4" in simd
