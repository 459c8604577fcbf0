"""Pictures from Python are the command line's, through the pictures crate."""

from __future__ import annotations

import json

import pytest

import nonholonomic as nh

PNG = b"\x89PNG\r\n\x1a\n"


def test_plan_plot_is_the_clis(cli, tmp_path):
    r = nh.Model("src-manipulator").plan()
    mine, theirs = tmp_path / "mine.svg", tmp_path / "cli.svg"
    assert r.plot(mine) == str(mine)
    cli("plan", "--plot", str(theirs), json_out=False)
    assert mine.read_text() == theirs.read_text()
    png = r.plot()
    assert png.startswith(PNG) and len(png) > 1000
    r.plot(tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes().startswith(PNG)
    csv_mine, csv_cli = tmp_path / "m.csv", tmp_path / "c.csv"
    r.to_csv(csv_mine)
    cli("plan", "--trajectory", str(csv_cli), json_out=False)
    assert csv_mine.read_text() == csv_cli.read_text()


def test_maneuver_plot_is_the_clis(cli, tmp_path):
    r = nh.Model("chaplygin-sphere").plan(method="perturbation")
    mine, theirs = tmp_path / "mine.svg", tmp_path / "cli.svg"
    r.plot(mine)
    cli("plan", "--model", "chaplygin-sphere", "--method", "perturbation", "--plot", str(theirs), json_out=False)
    assert mine.read_text() == theirs.read_text()


def test_simulation_and_grid_pictures(cli, tmp_path):
    m = nh.Model("src-manipulator")
    r = m.plan()
    s = m.simulate(r)
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(r.to_dict()))
    s.plot(tmp_path / "s.svg")
    cli("simulate", "--control", str(f), "--plot", str(tmp_path / "c.svg"), json_out=False)
    assert (tmp_path / "s.svg").read_text() == (tmp_path / "c.svg").read_text()
    g = m.singularity_grid(coordinate_range=(0, 3, 4), param_range=(-0.2, 0.2, 3))
    g.plot(tmp_path / "g.svg")
    cli("singularity", "--grid", "--grid-range", "0:3:4", "--grid-param-range=-0.2:0.2:3",
        "--output", str(tmp_path / "g.csv"), "--plot", str(tmp_path / "gc.svg"), json_out=False)
    assert (tmp_path / "g.svg").read_text() == (tmp_path / "gc.svg").read_text()
    assert g._repr_png_().startswith(PNG)


def test_jupyter_display():
    r = nh.Model("unicycle").plan()
    html = r._repr_html_()
    assert "nonholonomic plan" in html and "data:image/png;base64," in html
    assert r._repr_png_().startswith(PNG)
    assert "converged" in repr(r)


def test_bad_picture_path():
    r = nh.Model("unicycle").plan()
    with pytest.raises(ValueError):
        r.plot("picture.bmp")


def test_matplotlib_figure():
    from conftest import optional

    optional("matplotlib", "matplotlib is not installed")
    fig = nh.Model("unicycle").plan().figure()
    assert len(fig.axes) == 2


def test_animate_is_the_clis(cli, tmp_path):
    m = nh.Model("src-manipulator")
    mine, theirs = tmp_path / "a.svg", tmp_path / "b.svg"
    assert m.animate(mine, frames=12) == 12
    cli("animate", "--output", str(theirs), "--frames", "12", json_out=False)
    assert mine.read_text() == theirs.read_text()
    r = nh.Model("unicycle").plan()
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(r.to_dict()))
    r.animate(tmp_path / "u.gif", frames=8)
    cli("animate", "--model", "unicycle", "--control", str(f), "--frames", "8", "--output", str(tmp_path / "c.gif"),
        json_out=False)
    assert (tmp_path / "u.gif").read_bytes() == (tmp_path / "c.gif").read_bytes()
    assert (tmp_path / "u.gif").read_bytes()[:3] == b"GIF"
    with pytest.raises(ValueError, match="frames must be at least 2"):
        m.animate(tmp_path / "x.gif", frames=1)
    with pytest.raises(ValueError):
        m.animate(tmp_path / "x.png")


def test_quickstart_example_runs(tmp_path):
    import runpy
    import sys

    from conftest import ROOT, optional

    optional("sympy", "sympy is not installed")

    argv = sys.argv
    sys.argv = ["quickstart.py", str(tmp_path)]
    try:
        runpy.run_path(str(ROOT / "examples" / "python" / "quickstart.py"), run_name="__main__")
    finally:
        sys.argv = argv
    for f in ("plan.png", "sigma_map.svg", "motion.svg"):
        assert (tmp_path / f).stat().st_size > 0


@pytest.mark.parametrize("task,params", [("T07", {"p3": 0.25}), ("unicycle-sideways", None)])
def test_report_is_the_clis(cli, tmp_path, task, params):
    import re

    if task not in nh.tasks():
        pytest.skip(f"no task {task}")
    mine = nh.report(task, tmp_path / "mine", params=params)
    args = ["report", "--task", task, "--output", str(tmp_path / "cli")]
    for k, v in (params or {}).items():
        args += ["--param", f"{k}={v}"]
    cli(*args, json_out=False)

    def norm(p):
        text = open(p, encoding="utf-8").read().replace(str(tmp_path / "mine"), "OUT").replace(str(tmp_path / "cli"), "OUT")
        return re.sub(r"[0-9.]+ ms", "T ms", text)

    assert norm(mine) == norm(tmp_path / "cli" / "index.html")
    for f in ("plan0.png", "animation.gif"):
        assert (tmp_path / "mine" / f).read_bytes() == (tmp_path / "cli" / f).read_bytes()


def test_a_chaplygin_maneuver_animates_through_the_facade(tmp_path):
    # The default maneuver's perturbative plan, as `nonholonomic animate --model chaplygin-sphere`.
    n = nh.Model("chaplygin-sphere").animate(tmp_path / "sphere.svg", frames=5)
    assert n == 5
    assert "<svg" in (tmp_path / "sphere.svg").read_text(encoding="utf-8")
