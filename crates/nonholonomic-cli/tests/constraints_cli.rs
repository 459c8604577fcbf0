//! Issue 13 on the command line: `--bound NAME=LO..HI`, `--constraint
//! EXPR`, model files with `[bounds]`/`[[constraint]]`; bad limits exit 2
//! with one line, an infeasible plan exits 1, `--json` reports each
//! constraint's smallest margin.

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nonholonomic"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn example(name: &str) -> String {
    format!(
        "{}/../../examples/models/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn one_line_error(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn a_bounded_plan_reports_its_constraints_in_json() {
    let out = run(&[
        "plan",
        "--task",
        "T02",
        "--refine-energy",
        "--bound",
        "theta2=0.3..2.8",
        "--bound",
        "s1=-5.5..5.5",
        "--bound",
        "s2=..5.5",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["status"], "converged");
    let cs = v["constraints"].as_array().expect("constraints");
    assert_eq!(cs.len(), 3);
    assert_eq!(cs[0]["name"], "theta2");
    assert_eq!(cs[0]["kind"], "state_bound");
    assert_eq!(cs[2]["description"], "s2 <= 5.5");
    for c in cs {
        assert!(c["margin"].as_f64().expect("margin") >= -1e-6);
        assert!(c["t"].as_f64().is_some());
    }
    assert!(v["max_constraint_violation"].as_f64().expect("number") <= 1e-6);
}

#[test]
fn the_summary_lists_the_constraints() {
    let out = run(&[
        "plan",
        "--model",
        "unicycle",
        "--start",
        "0,0.6,0",
        "--goal",
        "2,0.6,0",
        "--harmonics",
        "3",
        "--constraint",
        "(x-1)^2 + (y-1.2)^2 - 1",
        "--constraint",
        "(x-1)^2 + (y+1.2)^2 - 1",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("constraints: worst violation"), "{text}");
    assert!(
        text.contains("(x-1)^2 + (y-1.2)^2 - 1 >= 0: smallest margin"),
        "{text}"
    );
}

#[test]
fn model_file_limits_are_used_by_default() {
    let out = run(&[
        "plan",
        "--model",
        &example("unicycle-doorway.toml"),
        "--harmonics",
        "3",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let names: Vec<&str> = v["constraints"]
        .as_array()
        .expect("constraints")
        .iter()
        .map(|c| c["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["v", "upper jamb", "lower jamb"]);
}

#[test]
fn infeasible_limits_exit_1_with_the_worst_violation() {
    let out = run(&[
        "plan", "--task", "T02", "--bound", "s1=-1..1", "--bound", "s2=-1..1",
    ]);
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("status: infeasible"), "{text}");
}

#[test]
fn bad_limits_exit_2_with_one_line() {
    for (args, needle) in [
        (
            vec!["--bound", "nope=0..1"],
            "--bound nope: not a state or an input",
        ),
        (vec!["--bound", "theta2=2..1"], "exceeds the upper limit"),
        (vec!["--bound", "theta2=0.5"], "no '..'"),
        (vec!["--bound", "theta2=a..1"], "not a number"),
        (
            vec!["--bound", "theta2=.."],
            "give a lower or an upper limit",
        ),
        (vec!["--bound", "theta2=1.6..2"], "the start has theta2"),
        (vec!["--constraint", "theta2 +"], "does not parse"),
        (vec!["--constraint", "x - 1"], "unknown symbol 'x'"),
        (vec!["--constraint", "1 - theta2"], "the start violates"),
    ] {
        let mut all = vec!["plan", "--task", "T02"];
        all.extend(args.iter().copied());
        let err = one_line_error(&run(&all));
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn model_file_bounds_with_an_empty_or_undefined_range_are_load_errors() {
    let unicycle = std::fs::read_to_string(example("unicycle.toml")).expect("example");
    let dir = std::env::temp_dir().join(format!("nh-bounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    for (i, (range, needle)) in [
        ("[inf, 1.0]", "needs lo <= hi"),
        ("[0.5, -inf]", "needs lo <= hi"),
        ("[nan, 1.0]", "needs lo <= hi"),
    ]
    .into_iter()
    .enumerate()
    {
        let text = unicycle.replacen("[task]", &format!("[bounds]\ntheta = {range}\n\n[task]"), 1);
        let path = dir.join(format!("bounds-{i}.toml"));
        std::fs::write(&path, text).expect("write");
        let err = one_line_error(&run(&["plan", "--model", path.to_str().expect("path")]));
        assert!(err.contains(needle), "{range}: {err}");
    }
    // Integer bounds are numbers like any other.
    let text = unicycle.replacen("[task]", "[bounds]\ntheta = [0, 3]\n\n[task]", 1);
    let path = dir.join("bounds-int.toml");
    std::fs::write(&path, text).expect("write");
    let o = run(&["plan", "--model", path.to_str().expect("path"), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["constraints"][0]["name"], "theta");
}

#[test]
fn a_chaplygin_maneuver_keeps_its_files_limits_and_takes_more() {
    let file = example("chaplygin-sphere-obstacle.toml");
    let out = run(&[
        "plan",
        "--model",
        &file,
        "--method",
        "jacobian",
        "--xf",
        "0.02,0",
        "--bound",
        "rdot1=-5..5",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["status"], "converged");
    let names: Vec<&str> = v["constraints"]
        .as_array()
        .expect("constraints")
        .iter()
        .filter_map(|c| c["name"].as_str())
        .collect();
    assert_eq!(names, ["rdot1", "u1", "u2", "u3", "disc"]);
    assert!(v["max_constraint_violation"].as_f64().expect("number") <= 1e-6);
    // The summary lists them; the perturbative planner refuses them.
    let out = run(&[
        "plan", "--model", &file, "--method", "jacobian", "--xf", "0.02,0",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("constraints: worst violation") && text.contains("disc"),
        "{text}"
    );
    let err = one_line_error(&run(&[
        "plan",
        "--model",
        &file,
        "--method",
        "perturbation",
    ]));
    assert!(err.contains("jacobian"), "{err}");
}

/// The `<text>` contents of an SVG file.
fn svg_texts(path: &std::path::Path) -> Vec<String> {
    let svg = std::fs::read_to_string(path).expect("an SVG was written");
    svg.split("<text")
        .skip(1)
        .filter_map(|chunk| {
            let start = chunk.find('>')? + 1;
            let end = chunk.find("</text>")?;
            chunk.get(start..end).map(|t| t.trim().to_string())
        })
        .collect()
}

#[test]
fn plots_and_animations_draw_the_limits_and_obstacles() {
    let dir = std::env::temp_dir().join(format!("nh-limits-pictures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let doorway = example("unicycle-doorway.toml");
    // The speed bound |v| <= 4 is active: its band is in the controls panel.
    let plot = dir.join("plan.svg");
    let plot_arg = plot.to_string_lossy().to_string();
    let out = run(&[
        "plan",
        "--model",
        &doorway,
        "--harmonics",
        "3",
        "--plot",
        &plot_arg,
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let texts = svg_texts(&plot);
    assert!(texts.iter().any(|t| t == "limits"), "{texts:?}");
    // The stroboscopic picture shows the jambs (keyed) and, with a bound on
    // y given on the command line, the bound's line.
    let strobe = dir.join("animation.svg");
    let strobe_arg = strobe.to_string_lossy().to_string();
    let out = run(&[
        "animate",
        "--model",
        &doorway,
        "--frames",
        "12",
        "--output",
        &strobe_arg,
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let texts = svg_texts(&strobe);
    assert!(
        texts.iter().any(|t| t == "obstacle (h &lt; 0)"),
        "{texts:?}"
    );
    assert!(!texts.iter().any(|t| t == "limits"), "{texts:?}");
    let out = run(&[
        "animate",
        "--model",
        &doorway,
        "--frames",
        "12",
        "--bound",
        "y=-0.3..",
        "--output",
        &strobe_arg,
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let texts = svg_texts(&strobe);
    assert!(texts.iter().any(|t| t == "limits"), "{texts:?}");
    // A Chaplygin simulation draws its file's torque bounds (which the
    // perturbative plan breaks); the built-in sphere has none.
    for (model, keyed) in [
        (example("chaplygin-sphere-obstacle.toml"), true),
        ("chaplygin-sphere".to_string(), false),
    ] {
        let out = run(&[
            "simulate",
            "--model",
            &model,
            "--xf",
            "0.02,0",
            "--samples",
            "60",
            "--plot",
            &plot_arg,
        ]);
        assert_eq!(out.status.code(), Some(0), "{out:?}");
        let texts = svg_texts(&plot);
        assert_eq!(
            texts.iter().any(|t| t == "limits"),
            keyed,
            "{model}: {texts:?}"
        );
    }
    // Without limits, neither key.
    let out = run(&[
        "animate",
        "--model",
        "unicycle",
        "--frames",
        "12",
        "--output",
        &strobe_arg,
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let texts = svg_texts(&strobe);
    assert!(
        !texts
            .iter()
            .any(|t| t.starts_with("obstacle") || t == "limits"),
        "{texts:?}"
    );
    // A bad --bound on animate is the same one-line error as on plan.
    let err = one_line_error(&run(&[
        "animate",
        "--model",
        &doorway,
        "--bound",
        "y",
        "--output",
        &strobe_arg,
    ]));
    assert!(err.contains("--bound y: no '='"), "{err}");
}
