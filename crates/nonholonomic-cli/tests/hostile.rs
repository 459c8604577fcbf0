//! Hostile input (issue 14): every case runs under a time budget and must
//! end with a clear one-line error (exit 2) or its honest outcome — never a
//! panic, a hang, a false claim, or a lost or truncated file.

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Seconds a hostile case may take (each is refused or done in well under one).
const BUDGET: Duration = Duration::from_secs(60);

/// Address-space budget of a hostile case (`prlimit --as`, where the tool
/// exists): a case that tries to allocate its way out fails instead of
/// taking the machine's memory.
const MEMORY_BUDGET_BYTES: u64 = 4 << 30;

fn bin() -> Command {
    let exe = env!("CARGO_BIN_EXE_nonholonomic");
    let limited = cfg!(target_os = "linux")
        && Command::new("prlimit")
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
    if limited {
        let mut c = Command::new("prlimit");
        c.arg(format!("--as={MEMORY_BUDGET_BYTES}")).arg(exe);
        c
    } else {
        Command::new(exe)
    }
}

/// Run with a time budget, killing the process when it is exceeded.
fn run_with(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("waits").is_some() {
            return child.wait_with_output().expect("output");
        }
        if start.elapsed() > BUDGET {
            let _ = child.kill();
            panic!("{cmd:?} ran past its {BUDGET:?} budget");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn run(args: &[&str]) -> Output {
    let mut c = bin();
    c.args(args);
    run_with(c)
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nh-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 2 with one `error:` line naming `needle`, no panic.
fn assert_refused(o: &Output, what: &str, needle: &str) {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{what}: exit {:?}: {err}",
        o.status.code()
    );
    assert!(err.starts_with("error:"), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert!(err.contains(needle), "{what}: '{needle}' not in {err}");
}

#[test]
fn reads_are_bounded_whatever_the_file_is() {
    for path in ["/dev/zero", "/dev/urandom"] {
        if !std::path::Path::new(path).exists() {
            continue;
        }
        let o = run(&["plan", "--model", path]);
        assert_refused(&o, path, "more than");
        let o = run(&["simulate", "--control", path]);
        assert_refused(&o, path, "more than");
    }
    #[cfg(unix)]
    {
        let link = temp("zero.toml");
        let _ = std::fs::remove_file(&link);
        if std::os::unix::fs::symlink("/dev/zero", &link).is_ok() {
            let o = run(&["check-model", link.to_str().expect("path")]);
            assert_refused(&o, "symlink to /dev/zero", "more than");
        }
    }
    let dir = std::env::temp_dir();
    let o = run(&["plan", "--model", &format!("{}/", dir.display())]);
    assert_refused(&o, "a folder", "directory");
}

#[test]
fn a_full_standard_output_is_an_error_not_a_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return;
    };
    for args in [
        &["plan", "--json"][..],
        &["models"],
        &["analyze"],
        &["simulate", "--coefficients", "1,0,0,0,0;0,1,0,0,0"],
        &["singularity"],
        &["normal-form"],
    ] {
        let mut c = bin();
        c.args(args).stdout(full.try_clone().expect("clone"));
        let o = c.stderr(Stdio::piped()).output().expect("runs");
        assert_refused(
            &o,
            &format!("{args:?} > /dev/full"),
            "cannot write to standard output",
        );
    }
}

#[test]
fn tolerances_that_cannot_be_honoured_are_refused() {
    assert_refused(&run(&["plan", "--rtol", "1e300"]), "rtol", "--rtol");
    assert_refused(
        &run(&["plan", "--rtol", "1e-3"]),
        "rtol",
        "cannot be honoured",
    );
    assert_refused(&run(&["plan", "--tol", "1e300"]), "tol", "--tol");
    assert_refused(
        &run(&[
            "plan",
            "--model",
            "chaplygin-sphere",
            "--method",
            "jacobian",
            "--tol",
            "1",
        ]),
        "tol (Chaplygin)",
        "--tol",
    );
    assert_refused(
        &run(&[
            "simulate",
            "--rtol",
            "1",
            "--coefficients",
            "1,0,0,0,0;0,1,0,0,0",
        ]),
        "simulate rtol",
        "--rtol",
    );
}

#[test]
fn converged_means_reached_whatever_the_users_integrator_tolerance() {
    // A loose working tolerance: the verification still runs at ≤ 1e-12,
    // and an independent re-simulation at 1e-14 reaches the goal.
    for task in ["T01", "T05", "T10"] {
        let o = run(&["plan", "--task", task, "--rtol", "1e-8", "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        if v["status"] != "converged" {
            assert_eq!(o.status.code(), Some(1), "{task}: {}", stderr(&o));
            continue;
        }
        let rtol = v["verification"]["rtol"].as_f64().expect("verified");
        assert!(rtol <= 1e-12, "{task}: verified at {rtol}");
        let plan = temp(&format!("{task}-loose.json"));
        std::fs::write(&plan, &o.stdout).expect("write");
        let s = run(&[
            "simulate",
            "--control",
            plan.to_str().expect("path"),
            "--rtol",
            "1e-14",
            "--json",
        ]);
        let sv: serde_json::Value = serde_json::from_slice(&s.stdout).expect("json");
        let q: Vec<f64> = serde_json::from_value(sv["final_state"].clone()).expect("q");
        let goal: Vec<f64> = serde_json::from_value(v["goal"].clone()).expect("goal");
        let err = q
            .iter()
            .zip(&goal)
            .map(|(a, b)| {
                let d = (a - b).rem_euclid(std::f64::consts::TAU);
                d.min(std::f64::consts::TAU - d).powi(2)
            })
            .sum::<f64>()
            .sqrt();
        assert!(
            err <= 2e-10,
            "{task}: re-simulated end point misses by {err}"
        );
    }
}

#[test]
fn a_control_file_is_read_to_the_last_bit() {
    // 0.23071732627455319 and its neighbour 0.2307173262745532 are two
    // doubles; a reader without exact float parsing took the first for the
    // second (and the simulation of a saved plan drifted by an ulp).
    let f = temp("exact.json");
    let text = r#"{"basis": "fourier", "horizon": 1.0, "harmonics": 2, "coefficients": [[1.5707963267948966, 2.3295233763760663, 0.03335266158272857, 0.062261164271997224, -0.03724899287050685], [-0.7853981633974482, 0.3775913141366987, 2.3026616631769974, 0.23071732627455319, 0.008651337402261372]]}"#;
    std::fs::write(&f, text).expect("write");
    let o = run(&["simulate", "--control", f.to_str().expect("path"), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let written: serde_json::Value = serde_json::from_str(text).expect("json");
    let bits = |v: &serde_json::Value| -> Vec<u64> {
        v["coefficients"]
            .as_array()
            .expect("rows")
            .iter()
            .flat_map(|r| {
                r.as_array()
                    .expect("row")
                    .iter()
                    .map(|c| c.as_f64().expect("f64").to_bits())
            })
            .collect()
    };
    assert_eq!(bits(&v["control"]), bits(&written));
    assert_eq!(
        v["control"]["coefficients"][1][3]
            .as_f64()
            .map(f64::to_bits),
        Some(0.230_717_326_274_553_19_f64.to_bits())
    );
}

#[test]
fn a_plan_file_is_simulated_on_its_own_model_and_parameters() {
    let plan = temp("t10.json");
    let o = run(&["plan", "--task", "T10", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::write(&plan, &o.stdout).expect("write");
    let p = plan.to_str().expect("path");
    // Without -p p3=-0.3: the file's p3 and start, so the goal is reached.
    let o = run(&["simulate", "--control", p, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["params"]["p3"], -0.3);
    let q: Vec<f64> = serde_json::from_value(v["final_state"].clone()).expect("state");
    let goal = [-0.4, 3.7, 0.06];
    let err = q
        .iter()
        .zip(goal)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-8, "ends {err} from T10's goal");
    // A contradicting model or parameter is refused.
    assert_refused(
        &run(&["simulate", "--control", p, "--model", "unicycle"]),
        "model",
        "planned on model",
    );
    assert_refused(
        &run(&["simulate", "--control", p, "-p", "p3=0.1"]),
        "param",
        "p3 = -0.3",
    );
    // Repeating the file's value is fine.
    let o = run(&["simulate", "--control", p, "-p", "p3=-0.3"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The file fixes the basis: a basis option would be ignored, so it is refused.
    assert_refused(
        &run(&["simulate", "--control", p, "--harmonics", "5"]),
        "basis",
        "fixes the basis",
    );
    // A key given twice is ambiguous (plain JSON readers keep the last).
    let plan_text = std::fs::read_to_string(&plan).expect("read");
    let dup = temp("dup.json");
    std::fs::write(
        &dup,
        plan_text.replacen("\"basis\"", "\"basis\": \"legendre\", \"basis\"", 1),
    )
    .expect("write");
    assert_refused(
        &run(&["simulate", "--control", dup.to_str().expect("path")]),
        "duplicated key",
        "\"basis\" is given twice",
    );
}

#[test]
fn options_that_do_not_apply_and_malformed_counts_are_refused() {
    for (args, needle) in [
        // a negative count is a bad value, not an unknown flag
        (&["plan", "--harmonics", "-1"][..], "-1 is negative"),
        (&["plan", "--max-iter", "2.5"], "not a whole number"),
        (&["analyze", "--depth", "x"], "not a number"),
        // a size option of another basis
        (
            &["plan", "--degree", "3"],
            "--degree sizes the legendre basis",
        ),
        (
            &["plan", "--basis", "legendre", "--harmonics", "3"],
            "--harmonics sizes the fourier basis",
        ),
        // the perturbative planner has no iterations or tolerance
        (
            &[
                "plan",
                "--model",
                "chaplygin-sphere",
                "--method",
                "perturbation",
                "--tol",
                "1e-3",
                "--max-iter",
                "3",
            ],
            "--tol, --max-iter are options of the exact planner",
        ),
        // the end-point method of task plans, on a maneuver
        (
            &[
                "plan",
                "--model",
                "chaplygin-sphere",
                "--endpoint",
                "quadrature",
            ],
            "--endpoint applies to task plans",
        ),
        // a finite grid bound too large for a state
        (
            &["singularity", "--grid", "--grid-range", "0:1e308:5"],
            "--grid-range has the bound 1e308",
        ),
    ] {
        assert_refused(&run(args), &format!("{args:?}"), needle);
    }
}

#[cfg(target_os = "linux")]
#[test]
fn an_output_that_cannot_be_written_is_refused_before_the_work_naming_it() {
    let o = run(&["plan", "--plot", "/proc/nh-plot.png"]);
    assert_refused(
        &o,
        "unwritable folder",
        "--plot '/proc/nh-plot.png': cannot write",
    );
    assert!(!stderr(&o).contains("partial"), "{}", stderr(&o));
}

#[test]
fn a_bad_chaplygin_file_is_one_line_with_its_place() {
    let path = temp("bad-chaplygin.toml");
    std::fs::write(&path, "[chaplygin]\nradius = 1.0\nmass = \"x\"\n").expect("write");
    let o = run(&["plan", "--model", path.to_str().expect("path")]);
    assert_refused(&o, "chaplygin file", "line 3, column 8: invalid type");
    assert_eq!(stderr(&o).trim_end().lines().count(), 1, "{}", stderr(&o));
}

#[test]
fn the_models_table_is_aligned() {
    let o = run(&["models"]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    // Within each model, the descriptions of its parameters start in one column.
    for block in text.split("\n\n") {
        // the column after "--param NAME=VALUE" and its padding
        let cols: Vec<usize> = block
            .lines()
            .filter(|l| l.trim_start().starts_with("--param"))
            .map(|l| {
                let setting = l.split_whitespace().nth(1).expect("setting");
                let end = l.find(setting).expect("in line") + setting.len();
                end + l[end..].chars().take_while(|c| *c == ' ').count()
            })
            .collect();
        assert!(cols.windows(2).all(|w| w[0] == w[1]), "misaligned: {block}");
    }
}

#[test]
fn a_failed_command_keeps_the_users_files() {
    let csv = temp("keep.csv");
    std::fs::write(&csv, "precious").expect("write");
    let c = csv.to_str().expect("path");
    // A bad plot format is found before planning, and the CSV is untouched.
    let o = run(&["plan", "--trajectory", c, "--plot", "/tmp/x.bmp"]);
    assert_refused(&o, "bad plot format", ".svg");
    assert_eq!(std::fs::read_to_string(&csv).expect("read"), "precious");
    // The σ-grid does not overwrite its CSV when its plot cannot be written.
    let o = run(&[
        "singularity",
        "--grid",
        "--grid-range",
        "0:1:2",
        "--grid-param-range",
        "0:0.1:2",
        "--output",
        c,
        "--plot",
        "/tmp/x.jpg",
    ]);
    assert_refused(&o, "grid plot format", ".svg");
    assert_eq!(std::fs::read_to_string(&csv).expect("read"), "precious");
    // A missing folder is found before the work.
    let o = run(&["plan", "--trajectory", "/no/such/folder/t.csv"]);
    assert_refused(&o, "missing folder", "does not exist");
    // A successful write replaces the file whole, and leaves no temporary file.
    let o = run(&["plan", "--trajectory", c]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).expect("read");
    assert!(
        text.starts_with("t,theta1"),
        "{}",
        &text[..20.min(text.len())]
    );
    let dir = csv.parent().expect("dir");
    let partial = std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(Result::ok)
        .any(|e| e.file_name().to_string_lossy().contains(".partial-"));
    assert!(!partial, "a temporary file was left behind");
}

/// A unicycle file whose first field entry is `expr`.
fn unicycle_with(expr: &str, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/unicycle.toml"
    ))
    .expect("example model");
    let path = temp(name);
    std::fs::write(
        &path,
        text.replace("[\"cos(theta)\", \"0\"]", &format!("[\"{expr}\", \"0\"]")),
    )
    .expect("write");
    path
}

#[test]
fn undefined_derivatives_are_reported_where_and_which_never_a_panic_or_a_hang() {
    for (i, expr) in [
        "sqrt(x)",
        "x^0.5",
        "sqrt(x^2+y^2)",
        "acos(1-x)",
        "2^(x+1020)",
    ]
    .iter()
    .enumerate()
    {
        let path = unicycle_with(expr, &format!("undefined{i}.toml"));
        let p = path.to_str().expect("path");
        for cmd in ["analyze", "check-model"] {
            let o = if cmd == "analyze" {
                run(&["analyze", "--model", p])
            } else {
                run(&["check-model", p])
            };
            assert_refused(
                &o,
                &format!("{cmd} {expr}"),
                "is not defined at q = [0.0, 0.0, 0.0]",
            );
            assert!(
                stderr(&o).contains("the field ["),
                "{expr}: names the bracket"
            );
        }
    }
    let o = run(&["analyze", "--model", "kinematic-car", "-p", "L=1e-300"]);
    assert_refused(&o, "car L=1e-300", "is not defined");
    // Planning the same car ends with a status (exit 1), not a hang.
    let o = run(&[
        "plan",
        "--model",
        "kinematic-car",
        "-p",
        "L=1e-300",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
}

#[test]
fn work_too_large_to_finish_is_refused_with_its_limit() {
    for (args, needle) in [
        (&["plan", "--harmonics", "100000"][..], "at most 2001"),
        (
            &[
                "plan",
                "--basis",
                "piecewise-constant",
                "--segments",
                "100000",
            ],
            "at most 2001",
        ),
        (
            &[
                "singularity",
                "--grid",
                "--grid-range",
                "0:1:10000",
                "--grid-param-range",
                "0:1:10000",
            ],
            "--grid-param-range",
        ),
        (&["animate", "--frames", "100000"], "2000 supported"),
        (
            &["plan", "--model", "chaplygin-sphere", "--xf", "1e10,0"],
            "ball radii",
        ),
        (
            &["plan", "--model", "chaplygin-sphere", "--xf", "50,0"],
            "exact planner's 20 ball radii",
        ),
        (
            &["plan", "--model", "chaplygin-sphere", "--horizon", "1000"],
            "at most 200",
        ),
        (
            &["plan", "--model", "chaplygin-sphere", "--zf", "4,0,0"],
            "< π",
        ),
        (
            &[
                "plan",
                "--model",
                "chaplygin-sphere",
                "--method",
                "perturbation",
                "--guess",
                "zero",
            ],
            "exact planner",
        ),
    ] {
        assert_refused(&run(args), &format!("{args:?}"), needle);
    }
}

#[test]
fn a_model_file_is_checked_where_it_is_used_not_at_its_own_task_start() {
    let path = unicycle_with("1/x", "inverse.toml");
    let p = path.to_str().expect("path");
    // Its task starts at x = 0, where 1/x is undefined: the default task is refused…
    assert_refused(
        &run(&["plan", "--model", p]),
        "default start",
        "not defined",
    );
    // …but a start away from x = 0 plans.
    let o = run(&["plan", "--model", p, "--start", "1,0,0", "--goal", "1,1,0"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // A goal too large to be a state is bad input, not a divergence.
    assert_refused(
        &run(&["plan", "--start", "0,0,0", "--goal", "1e308,0,0"]),
        "huge goal",
        "too large",
    );
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_long_work_and_keeps_the_users_files() {
    let out = temp("sigma-keep.csv");
    std::fs::write(&out, "keep\n").expect("write");
    let mut child = bin()
        .args([
            "singularity",
            "--grid",
            "--grid-range",
            "0:6.28:1000",
            "--grid-param-range",
            "-0.5:0.5:1000",
            "--output",
            out.to_str().expect("path"),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    std::thread::sleep(Duration::from_millis(700));
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success());
    let start = Instant::now();
    while child.try_wait().expect("waits").is_none() {
        assert!(start.elapsed() < BUDGET, "did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().expect("output");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).expect("read"), "keep\n");
    let dir = out.parent().expect("dir");
    let partial = std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .any(|e| e.file_name().to_string_lossy().contains(".partial-"));
    assert!(!partial, "a partial file was left behind");
}
