"""Bad input raises ValueError (FileNotFoundError for a missing file) with the
command line's one-line message, keyword arguments in place of flags; a Rust
panic surfaces as RuntimeError and the interpreter survives."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

import nonholonomic as nh

from conftest import cli_message


@pytest.mark.parametrize(
    "call,args",
    [
        (lambda: nh.Model("src-manipulator").plan(horizon=-1), ["plan", "--horizon", "-1"]),
        (lambda: nh.Model("src-manipulator").plan(tol=0), ["plan", "--tol", "0"]),
        (lambda: nh.Model("src-manipulator").plan(gamma=2), ["plan", "--gamma", "2"]),
        (lambda: nh.Model("src-manipulator").plan(start=[0, 1], goal=[0, 0, 0]), ["plan", "--start", "0,1", "--goal", "0,0,0"]),
        (lambda: nh.Model("src-manipulator").plan(start=[0, 1, 0]), ["plan", "--start", "0,1,0"]),
        (lambda: nh.Model("src-manipulator").plan(zf=[0.1, 0, 0]), ["plan", "--zf", "0.1,0,0"]),
        (lambda: nh.Model("src-manipulator").plan(method="perturbation"), ["plan", "--method", "perturbation"]),
        (lambda: nh.Model("chaplygin-sphere").plan(start=[0] * 3), ["plan", "--model", "chaplygin-sphere", "--start", "0,0,0"]),
        (lambda: nh.Model("no-such-model"), ["plan", "--model", "no-such-model"]),
        (lambda: nh.Model("src-manipulator", {"p4": 1}), ["plan", "--param", "p4=1"]),
        (lambda: nh.Model("src-manipulator", {"M": -1}), ["plan", "--param", "M=-1"]),
        (lambda: nh.Model.for_task("T99"), ["plan", "--task", "T99"]),
        (lambda: nh.Model("src-manipulator").analyze(rank_tol=2), ["analyze", "--rank-tol", "2"]),
        (lambda: nh.Model("src-manipulator").analyze(depth=0), ["analyze", "--depth", "0"]),
        (lambda: nh.Model("src-manipulator").analyze(at=[0, 0]), ["analyze", "--at", "0,0"]),
        (lambda: nh.Model("unicycle").normal_form(), ["normal-form", "--model", "unicycle"]),
        (lambda: nh.Model("src-manipulator").singularity(horizon=0), ["singularity", "--horizon", "0"]),
        (lambda: nh.Model("src-manipulator").singularity(family="circle"), ["singularity", "--family", "circle"]),
        (lambda: nh.Model("src-manipulator").simulate(), ["simulate"]),
    ],
)
def test_message_is_the_clis(cli, call, args):
    with pytest.raises(ValueError) as e:
        call()
    rc, _, err = cli(*args, json_out=False)
    assert rc == 2, err
    assert str(e.value) == cli_message(err)


def test_missing_file(cli):
    with pytest.raises(FileNotFoundError) as e:
        nh.Model("no/such/model.toml")
    _, _, err = cli("plan", "--model", "no/such/model.toml", json_out=False)
    assert str(e.value) == cli_message(err)


def test_bad_model_file(cli, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\n[[state]]\nname = "x"\n[[input]]\nname = "u"\n[fields]\ng = [["k*z"]]\n')
    with pytest.raises(ValueError) as e:
        nh.Model(str(f))
    _, _, err = cli("plan", "--model", str(f), json_out=False)
    assert str(e.value) == cli_message(err)


def test_nan_reaches_the_check():
    with pytest.raises(ValueError, match="start contains NaN, which is not finite"):
        nh.Model("src-manipulator").plan(start=[math.nan, 1, 0], goal=[0, 0, 0])


def test_python_side_checks():
    m = nh.Model("src-manipulator")
    with pytest.raises(ValueError, match="method 'newton' is not one of"):
        m.plan(method="newton")
    with pytest.raises(ValueError, match="basis 'wavelet'"):
        m.plan(basis="wavelet")
    with pytest.raises(TypeError):
        m.plan(no_such_option=1)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="zf has 2 entries but 3 are needed"):
        nh.Model("chaplygin-sphere").plan(zf=[0.1, 0.2])
    with pytest.raises(ValueError, match="give four integers greater than one"):
        nh.Model("chaplygin-sphere").plan(method="perturbation", k=[1, 2, 3, 4])
    with pytest.raises(ValueError, match="threads 0 must be at least 1"):
        m.plan_many([[0, 0, 0]], [[0, 0, 1]], threads=0)
    r = m.plan()
    with pytest.raises(ValueError, match="outside"):
        r.trajectory([0.0, 2.0])


def test_batch_row_errors_name_the_row():
    m = nh.Model("src-manipulator")
    with pytest.raises(ValueError, match=r"row 1: start contains NaN"):
        m.plan_many([[0, 1, 0], [0, math.nan, 0]], [[0.1, 1, 0], [0.1, 1, 0]])
    with pytest.raises(ValueError, match="starts has 2 rows but goals has 3"):
        m.plan_many([[0, 1, 0]] * 2, [[0.1, 1, 0]] * 3)
    with pytest.raises(ValueError, match="Chaplygin maneuvers"):
        nh.Model("chaplygin-sphere").plan_many([[0] * 3], [[0] * 3])


def test_panic_is_an_exception_and_the_interpreter_survives():
    from nonholonomic import _native

    with pytest.raises(RuntimeError, match="internal error in nonholonomic"):
        _native._panic_for_test()
    # still alive, and in a fresh interpreter as well
    assert nh.Model("unicycle").plan().converged
    code = "import nonholonomic._native as n\ntry:\n    n._panic_for_test()\nexcept RuntimeError:\n    print('survived')\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "survived"
