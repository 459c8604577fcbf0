//! End-to-end tests of the `nonholonomic` binary: outputs, exit codes, and a
//! clear one-line error (exit 2, no panic) for every kind of bad input.

use std::path::PathBuf;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nonholonomic"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nh-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Exit code 2, an `error:` line naming `needle`, and no panic or backtrace.
fn assert_bad_input(args: &[&str], needle: &str) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{args:?}: exit {:?}, stderr: {err}",
        o.status.code()
    );
    assert!(
        err.contains(needle),
        "{args:?}: stderr does not name '{needle}': {err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{args:?}: {err}"
    );
    assert!(err.starts_with("error:"), "{args:?}: {err}");
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_str(&stdout(o)).expect("stdout is one JSON object")
}

#[test]
fn plan_without_arguments_plans_t01() {
    let o = run(&["plan"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("task T01") && s.contains("converged"), "{s}");
}

#[test]
fn plan_json_has_the_documented_keys_and_a_resimulable_control() {
    let o = run(&[
        "plan",
        "--model",
        "src-manipulator",
        "--param",
        "p3=0.2",
        "--start",
        "0,1.5708,0",
        "--goal",
        "1.5708,0.7854,-0.91",
        "--horizon",
        "1",
        "--harmonics",
        "2",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    for key in [
        "status",
        "iterations",
        "endpoint_error",
        "final_state",
        "sigma_min",
        "control_energy",
        "wall_time_s",
        "control",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["status"], "converged");
    assert!(v["endpoint_error"].as_f64().expect("number") <= 1e-10);
    let c = &v["control"];
    assert_eq!(c["basis"], "fourier");
    assert_eq!(c["harmonics"], 2);
    let coef = c["coefficients"].as_array().expect("list");
    assert_eq!(coef.len(), 2);
    assert_eq!(coef[0].as_array().expect("list").len(), 5);
    // Energy = |λ|².
    let e: f64 = coef
        .iter()
        .flat_map(|r| r.as_array().expect("list"))
        .map(|x| x.as_f64().expect("f64").powi(2))
        .sum();
    assert!((e - v["control_energy"].as_f64().expect("f64")).abs() < 1e-9);
    // Re-simulating the control from the plan's own output reaches the goal.
    let path = temp("plan.json");
    std::fs::write(&path, stdout(&o)).expect("write");
    let s = run(&[
        "simulate",
        "--param",
        "p3=0.2",
        "--start",
        "0,1.5708,0",
        "--control",
        path.to_str().expect("utf8"),
        "--json",
    ]);
    assert_eq!(s.status.code(), Some(0), "{}", stderr(&s));
    let f = json(&s)["final_state"].clone();
    // The goal as typed on the command line (rounded π/2 and π/4, on purpose).
    #[allow(clippy::approx_constant)]
    let goal = [1.5708, 0.7854, -0.91];
    for (i, g) in goal.iter().enumerate() {
        assert!((f[i].as_f64().expect("f64") - g).abs() < 1e-9, "{f}");
    }
}

#[test]
fn trajectory_csv_has_header_and_samples() {
    let path = temp("traj.csv");
    let o = run(&[
        "plan",
        "--task",
        "T07",
        "--trajectory",
        path.to_str().expect("utf8"),
        "--samples",
        "50",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&path).expect("csv written");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,theta1,theta2,phi,s1,s2");
    assert_eq!(lines.len(), 52);
    let last: Vec<f64> = lines[51]
        .split(',')
        .map(|x| x.parse().expect("number"))
        .collect();
    assert!((last[0] - 1.0).abs() < 1e-12);
    assert!((last[3] + 0.91).abs() < 1e-9, "{last:?}");
}

#[test]
fn not_converging_exits_1_and_still_prints_the_result() {
    let o = run(&["plan", "--task", "T06", "--max-iter", "1", "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["status"], "max_iterations");
    assert!(v["final_state"].as_array().is_some_and(|a| a.len() == 3));
}

#[test]
fn models_lists_models_and_tasks() {
    let o = run(&["models"]);
    assert_eq!(o.status.code(), Some(0));
    let s = stdout(&o);
    for name in [
        "src-manipulator",
        "unicycle",
        "kinematic-car",
        "brockett",
        "chained-form",
        "p3",
        "T12",
    ] {
        assert!(s.contains(name), "missing {name}");
    }
    let v = json(&run(&["models", "--json"]));
    assert!(v["models"].as_array().is_some_and(|m| m.len() >= 7));
}

#[test]
fn simulate_inline_reproduces_the_reference_end_point() {
    let o = run(&[
        "simulate",
        "--start",
        "0,pi/2,0",
        "--coefficients",
        "0.3,0.2,-0.1,0.05,0;-0.4,0,0.25,0.1,-0.2",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let f = json(&o)["final_state"].clone();
    let want = [0.3, 1.170_796_326_794_897, -0.187_872_662_215_814];
    for (i, w) in want.iter().enumerate() {
        assert!((f[i].as_f64().expect("f64") - w).abs() < 1e-12, "{f}");
    }
}

#[test]
fn reference_model_tasks_plan_from_the_cli() {
    for task in [
        "unicycle-sideways",
        "car-parallel-park",
        "brockett-lift",
        "chained-lift",
    ] {
        let o = run(&["plan", "--task", task, "--json"]);
        assert_eq!(o.status.code(), Some(0), "{task}: {}", stderr(&o));
    }
}

#[test]
fn bad_input_is_exit_2_with_a_clear_message() {
    assert_bad_input(
        &["plan", "--model", "no-such-model"],
        "unknown model 'no-such-model'",
    );
    assert_bad_input(&["plan", "--param", "p4=1"], "no parameter 'p4'");
    assert_bad_input(&["plan", "--param", "p3"], "NAME=VALUE");
    assert_bad_input(&["plan", "--param", "m1=-1"], "m1");
    assert_bad_input(
        &["plan", "--start", "0,1", "--goal", "0,0,0"],
        "--start has 2 coordinates",
    );
    assert_bad_input(
        &["plan", "--start", "0,nan,0", "--goal", "0,0,0"],
        "not finite",
    );
    assert_bad_input(
        &["plan", "--start", "0,0,0", "--goal", "0,inf,0"],
        "not finite",
    );
    assert_bad_input(
        &["plan", "--start", "0,0,0", "--goal", "0,x,0"],
        "not a number",
    );
    assert_bad_input(&["plan", "--start", "0,0,0"], "--goal");
    assert_bad_input(&["plan", "--horizon", "0"], "--horizon");
    assert_bad_input(&["plan", "--horizon", "-1"], "--horizon");
    assert_bad_input(&["plan", "--tol", "0"], "--tol");
    assert_bad_input(&["plan", "--tol", "-1e-3"], "--tol");
    assert_bad_input(&["plan", "--harmonics", "0"], "harmonics");
    assert_bad_input(
        &["plan", "--basis", "piecewise-constant", "--segments", "0"],
        "segments",
    );
    assert_bad_input(&["plan", "--gamma", "1.5"], "--gamma");
    assert_bad_input(&["plan", "--task", "T99"], "unknown task 'T99'");
    assert_bad_input(
        &["plan", "--task", "T01", "--model", "unicycle"],
        "posed on model",
    );
    assert_bad_input(
        &["plan", "--guess", "/no/such/file.json"],
        "cannot read control file",
    );
    assert_bad_input(
        &["simulate", "--control", "/no/such/file.json"],
        "cannot read control file",
    );
    let bad = temp("bad.json");
    std::fs::write(&bad, "{\"basis\": \"fourier\", \"horizon\": 1").expect("write");
    assert_bad_input(
        &["simulate", "--control", bad.to_str().expect("utf8")],
        "not valid JSON",
    );
    std::fs::write(
        &bad,
        "{\"basis\": \"wavelet\", \"horizon\": 1, \"coefficients\": [[1],[2]]}",
    )
    .expect("write");
    assert_bad_input(
        &["simulate", "--control", bad.to_str().expect("utf8")],
        "unknown basis 'wavelet'",
    );
    assert_bad_input(
        &["simulate", "--coefficients", "1,2;3"],
        "needs 2 lists of 5 coefficients",
    );
    assert_bad_input(
        &[
            "simulate",
            "--coefficients",
            "1,2,3,4,5;1,2,3,4,5",
            "--horizon",
            "0",
        ],
        "horizon",
    );
    assert_bad_input(&["simulate"], "give the control");
    assert_bad_input(
        &[
            "simulate",
            "--model",
            "unicycle",
            "--coefficients",
            "1,2,3,4,5;1,2,3,4,5",
            "--start",
            "1,2",
        ],
        "--start has 2 coordinates",
    );
}

#[test]
fn clap_usage_errors_are_exit_2() {
    let o = run(&["plan", "--no-such-flag"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn analyze_reports_growth_vector_sets_and_normal_form() {
    let o = run(&["analyze", "--param", "p3=0.2", "--at", "0,0,0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["growth_vector"], serde_json::json!([2, 2, 3]));
    assert_eq!(v["bracket_generating"], true);
    assert_eq!(v["in_E"], false);
    assert_eq!(v["in_S"], true);
    assert_eq!(v["normal_form"], "32");
    assert_eq!(v["singular_values"].as_array().map(Vec::len), Some(3));
    let v = json(&run(&["analyze", "--at", "0,1,0", "--json"]));
    assert_eq!(v["normal_form"], "33");
    assert_eq!(v["growth_vector"], serde_json::json!([2, 3]));
    let v = json(&run(&[
        "analyze",
        "--model",
        "kinematic-car",
        "--at",
        "0,0,0.3,0.2",
        "--json",
    ]));
    assert_eq!(v["growth_vector"], serde_json::json!([2, 3, 4]));
    assert!(v["normal_form"].is_null() && v["in_S"].is_null());
    assert_eq!(run(&["analyze"]).status.code(), Some(0));
}

#[test]
fn analyze_bad_input_is_exit_2() {
    assert_bad_input(&["analyze", "--at", "0,1"], "--at has 2 coordinates");
    assert_bad_input(&["analyze", "--depth", "0"], "--depth 0");
    assert_bad_input(&["analyze", "--at", "0,nan,0"], "not finite");
    assert_bad_input(&["analyze", "--model", "nope"], "unknown model");
    assert_bad_input(&["analyze", "--rank-tol", "2"], "--rank-tol");
}

#[test]
fn singularity_reports_corollary_2_and_generic_controls() {
    let o = run(&[
        "singularity",
        "--family",
        "corollary2-case1",
        "--param",
        "p3=0.2",
        "--start",
        "0,1.1,0",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["singular"], true);
    assert!(v["ratio"].as_f64().expect("f64") < 1e-12);
    assert_eq!(
        v["gramian_singular_values"].as_array().map(Vec::len),
        Some(3)
    );
    assert_eq!(v["adjoint_final"].as_array().map(Vec::len), Some(3));
    assert!(v["extremal"]["max_p_g"].as_f64().expect("f64") < 1e-9);
    let v = json(&run(&["singularity", "--family", "loop", "--json"]));
    assert_eq!(v["singular"], false);
    assert!(v["adjoint_final"].is_null());
    let v = json(&run(&[
        "singularity",
        "--family",
        "corollary2-case2",
        "--start",
        "0,pi,0",
        "--json",
    ]));
    assert_eq!(v["singular"], true);
}

#[test]
fn singularity_grid_writes_a_csv_map() {
    let path = temp("map.csv");
    let o = run(&[
        "singularity",
        "--grid",
        "--family",
        "loop",
        "--grid-range",
        "0:3.1416:7",
        "--grid-param-range",
        "-0.2:0.2:3",
        "--output",
        path.to_str().expect("utf8"),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&path).expect("csv");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "theta2,p3,gramian_sigma_min,ratio");
    assert_eq!(lines.len(), 1 + 21);
    assert!(lines[1..].iter().all(|l| l.split(',').count() == 4));
}

#[test]
fn singularity_bad_input_is_exit_2() {
    assert_bad_input(
        &["singularity", "--family", "spiral"],
        "unknown control family 'spiral'",
    );
    assert_bad_input(
        &[
            "singularity",
            "--model",
            "unicycle",
            "--start",
            "0,0,0",
            "--family",
            "corollary2-case1",
        ],
        "src-manipulator only",
    );
    assert_bad_input(&["singularity", "--horizon", "0"], "--horizon");
    assert_bad_input(
        &["singularity", "--start", "1,2"],
        "--start has 2 coordinates",
    );
    assert_bad_input(
        &["singularity", "--grid", "--grid-range", "0:1"],
        "FROM:TO:N",
    );
    assert_bad_input(
        &["singularity", "--grid", "--grid-param", "p9"],
        "no parameter 'p9'",
    );
}

#[test]
fn normal_form_reports_the_transformation_and_its_residual() {
    let cases = [
        (vec!["--param", "p3=0.2", "--at", "0,1,0"], "31"),
        (vec!["--param", "p3=0.2", "--at", "0,0,0"], "32"),
        (vec!["--at", "0,1,0"], "33"),
        (vec!["--at", "0,pi,0"], "34"),
        (
            vec![
                "--model",
                "src-manipulator-29",
                "--param",
                "p3=0.2",
                "--at",
                "0.1,1.2,0",
            ],
            "31",
        ),
        (
            vec!["--model", "src-manipulator-30", "--at", "3.0,1,2"],
            "33",
        ),
        (
            vec!["--model", "src-manipulator-30", "--at", "pi,1,2"],
            "34",
        ),
        (
            vec![
                "--model",
                "src-manipulator-30",
                "--at",
                "3.0,1,2",
                "--form",
                "34",
            ],
            "34",
        ),
    ];
    for (extra, want) in cases {
        let mut args = vec!["normal-form", "--json"];
        args.extend(extra.iter().copied());
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        let v = json(&o);
        assert_eq!(v["normal_form"], want, "{args:?}");
        assert!(
            v["residual"].as_f64().expect("f64") <= 1e-12,
            "{args:?}: {}",
            v["residual"]
        );
        assert_eq!(v["z"].as_array().map(Vec::len), Some(3));
    }
}

#[test]
fn normal_form_bad_input_is_exit_2() {
    assert_bad_input(
        &["normal-form", "--form", "31", "--at", "0,1,0"],
        "does not apply with p3 = 0",
    );
    assert_bad_input(
        &["normal-form", "--form", "33", "--at", "0,0,0"],
        "does not apply on S",
    );
    assert_bad_input(
        &["normal-form", "--form", "34", "--at", "0,pi/2,0"],
        "does not apply at cos theta2 = 0",
    );
    assert_bad_input(&["normal-form", "--form", "35"], "--form 35");
    assert_bad_input(&["normal-form", "--model", "unicycle"], "SRC manipulator");
    assert_bad_input(&["normal-form", "--at", "0,1"], "--at has 2 coordinates");
}

#[test]
fn plots_are_svg_of_the_right_size_and_do_not_change_results() {
    let path = temp("plan.svg");
    let with = run(&[
        "plan",
        "--task",
        "T07",
        "--json",
        "--plot",
        path.to_str().expect("utf8"),
    ]);
    assert_eq!(with.status.code(), Some(0), "{}", stderr(&with));
    let svg = std::fs::read_to_string(&path).expect("plot written");
    assert!(
        svg.starts_with("<svg width=\"1000\" height=\"700\""),
        "{}",
        &svg[..80]
    );
    // One polyline per state and per input at least (plus the mesh).
    assert!(svg.matches("<polyline").count() >= 5, "too few curves");
    assert!(svg.contains("theta2") && svg.contains("s1") && svg.contains("T07"));
    let without = run(&["plan", "--task", "T07", "--json"]);
    let (a, b) = (json(&with), json(&without));
    for key in [
        "final_state",
        "endpoint_error",
        "control",
        "iterations",
        "control_energy",
    ] {
        assert_eq!(a[key], b[key], "--plot changed {key}");
    }
    let sim = temp("sim.svg");
    let o = run(&[
        "simulate",
        "--coefficients",
        "0.3,0.2,-0.1,0.05,0;-0.4,0,0.25,0.1,-0.2",
        "--plot",
        sim.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(&sim)
            .expect("plot")
            .contains("<polyline")
    );
    assert_bad_input(
        &["plan", "--plot", "/tmp/x.bmp"],
        "give a file name ending in .svg",
    );
}

/// Fraction of pixels that differ from the most common colour (0 for a blank image).
fn non_background_fraction(img: &image::RgbaImage) -> f64 {
    let mut counts = std::collections::HashMap::new();
    for p in img.pixels() {
        *counts.entry(p.0).or_insert(0usize) += 1;
    }
    let background = counts.values().copied().max().unwrap_or(0);
    1.0 - background as f64 / (img.width() * img.height()) as f64
}

#[test]
fn png_plots_have_the_right_size_and_are_not_blank() {
    let path = temp("plan.png");
    let o = run(&[
        "plan",
        "--task",
        "T03",
        "--plot",
        path.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let img = image::open(&path).expect("a PNG").to_rgba8();
    assert_eq!((img.width(), img.height()), (1000, 700));
    let f = non_background_fraction(&img);
    assert!(f > 0.02, "only {f} of the pixels are drawn");
}

#[test]
fn animations_are_gifs_with_frames_and_svgs_with_snapshots() {
    use image::AnimationDecoder;
    let gif = temp("anim.gif");
    let o = run(&[
        "animate",
        "--output",
        gif.to_str().expect("utf8"),
        "--frames",
        "12",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let decoder = image::codecs::gif::GifDecoder::new(std::fs::File::open(&gif).expect("gif"))
        .expect("a GIF");
    let frames = decoder.into_frames().collect_frames().expect("frames");
    assert_eq!(frames.len(), 12);
    let last = frames[11].buffer();
    assert_eq!((last.width(), last.height()), (640, 640));
    assert!(non_background_fraction(last) > 0.02);
    // Consecutive frames differ: the manipulator moves.
    assert_ne!(frames[0].buffer().as_raw(), last.as_raw());
    let svg = temp("anim.svg");
    let o = run(&[
        "animate",
        "--task",
        "unicycle-sideways",
        "--output",
        svg.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(&svg)
            .expect("svg")
            .contains("<polygon")
    );
    assert_bad_input(
        &["animate", "--output", "/tmp/a.mp4"],
        "give a file name ending in .gif or .svg",
    );
    assert_bad_input(&["animate", "--frames", "1"], "--frames");
}

#[test]
fn the_sigma_map_is_drawn_as_a_heat_map() {
    let (csv, png) = (temp("map2.csv"), temp("map2.png"));
    let o = run(&[
        "singularity",
        "--grid",
        "--family",
        "loop",
        "--grid-range",
        "0:6.3:20",
        "--grid-param-range",
        "-0.3:0.3:10",
        "--output",
        csv.to_str().expect("utf8"),
        "--plot",
        png.to_str().expect("utf8"),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let img = image::open(&png).expect("a PNG").to_rgba8();
    assert_eq!((img.width(), img.height()), (1000, 700));
    assert!(
        non_background_fraction(&img) > 0.3,
        "the map should fill most of the picture"
    );
}

fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|name| {
            std::env::var_os("PATH").and_then(|paths| {
                std::env::split_paths(&paths)
                    .map(|d| d.join(name))
                    .find(|p| p.is_file())
            })
        })
}

#[test]
fn the_report_is_one_self_contained_page_that_renders_in_headless_chromium() {
    let dir = temp("report");
    let o = run(&[
        "report",
        "--task",
        "T07",
        "--output",
        dir.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let page = dir.join("index.html");
    let html = std::fs::read_to_string(&page).expect("page written");
    assert!(html.contains("data:image/png;base64,") && html.contains("data:image/gif;base64,"));
    assert!(
        html.contains("nonholonomic report --task T07"),
        "the reproducing command is on the page"
    );
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no network resources"
    );
    let Some(browser) = chromium() else {
        assert!(
            std::env::var_os("NONHOLONOMIC_REQUIRE_BROWSER").is_none(),
            "chromium is required (NONHOLONOMIC_REQUIRE_BROWSER is set) but not installed"
        );
        eprintln!("skipping the browser check: chromium is not installed (.ci/run installs it)");
        return;
    };
    let flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ];
    let url = format!("file://{}", page.display());
    let profile = dir.join("profile-dom");
    let dom = Command::new(&browser)
        .args(flags)
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(["--dump-dom", &url])
        .output()
        .expect("chromium runs");
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-images=\"ok\""),
        "the page's images did not load: {}",
        &dom[..dom.len().min(300)]
    );
    let shot = dir.join("screenshot.png");
    let profile = dir.join("profile-shot");
    let o = Command::new(&browser)
        .args(flags)
        .arg(format!("--user-data-dir={}", profile.display()))
        .args([
            "--window-size=1100,1600",
            &format!("--screenshot={}", shot.display()),
            &url,
        ])
        .output()
        .expect("chromium runs");
    assert!(
        shot.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let img = image::open(&shot).expect("a PNG").to_rgba8();
    assert_eq!((img.width(), img.height()), (1100, 1600));
    assert!(
        non_background_fraction(&img) > 0.05,
        "the screenshot is blank"
    );
}

const UNICYCLE_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../examples/models/unicycle.toml"
);

#[test]
fn plan_on_a_model_file_converges() {
    let o = run(&["plan", "--model", UNICYCLE_FILE, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["status"], "converged", "{v}");
    assert!(v["endpoint_error"].as_f64().expect("error") <= 1e-10, "{v}");
    // Parameters of a file model are overridable like built-in ones.
    let car = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/kinematic-car.toml"
    );
    let o = run(&["plan", "--model", car, "--param", "L=0.8", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json(&o)["status"], "converged");
    for args in [
        &["simulate", "--coefficients", "1,0,0,0,0;0,1,0,0,0"][..],
        &["analyze"],
        &["singularity"],
    ] {
        let mut all = args.to_vec();
        all.extend(["--model", UNICYCLE_FILE]);
        let o = run(&all);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn bad_model_files_are_bad_input() {
    let bad = temp("bad-model.toml");
    std::fs::write(&bad, "name = \"x\"\n[[state]\nname = \"y\"\n").expect("write");
    let bad = bad.to_str().expect("utf-8 path").to_string();
    assert_bad_input(&["plan", "--model", &bad], "bad-model.toml:2:");
    let unknown = temp("unknown-symbol.toml");
    let text = std::fs::read_to_string(UNICYCLE_FILE)
        .expect("example")
        .replace("sin(theta)", "sin(phi)");
    std::fs::write(&unknown, text).expect("write");
    let unknown = unknown.to_str().expect("utf-8 path").to_string();
    assert_bad_input(&["simulate", "--model", &unknown], "unknown symbol 'phi'");
    assert_bad_input(
        &["plan", "--model", "no/such/model.toml"],
        "cannot read model file",
    );
    assert_bad_input(
        &["plan", "--model", UNICYCLE_FILE, "--param", "L=1"],
        "no parameter 'L'",
    );
}

#[test]
fn check_model_summarises_a_file_and_rejects_bad_ones() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/src-manipulator.toml"
    );
    let o = run(&["check-model", file, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["growth_vector"], serde_json::json!([2, 3]));
    assert_eq!(v["driftless"], true);
    assert_eq!(v["states"].as_array().map(Vec::len), Some(3));
    let v = json(&run(&["check-model", file, "--param", "p3=0.2", "--json"]));
    assert_eq!(v["driftless"], false);
    let bad = temp("bad_model.toml");
    std::fs::write(
        &bad,
        "name = \"x\"\n[[state]]\nname = \"x\"\n[[input]]\nname = \"u\"\n[fields]\ng = [[\"y\"]]\n",
    )
    .expect("write");
    assert_bad_input(&["check-model", bad.to_str().expect("utf8")], "y");
    assert_bad_input(&["check-model", "/no/such/model.toml"], "model.toml");
    assert_bad_input(&["check-model", "README.md"], "ending in .toml");
}
