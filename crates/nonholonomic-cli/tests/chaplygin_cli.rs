//! End-to-end tests of `plan` and `simulate` on the Chaplygin sphere/top:
//! JSON keys, re-simulation of a returned plan, CSV columns, exit codes.

use std::path::PathBuf;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nonholonomic"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nh-chaplygin-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn json(o: &Output) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "{}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("stdout is one JSON object")
}

fn vec_of(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn assert_bad_input(args: &[&str], needle: &str) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: '{needle}' not in: {err}");
    assert!(
        err.starts_with("error:") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn perturbative_plan_json_has_the_paper_parameters() {
    let v = json(&run(&[
        "plan",
        "--model",
        "chaplygin-sphere",
        "--method",
        "perturbation",
        "--zf=0.006,-0.006,0.006",
        "--x-tilde-3",
        "0",
        "--json",
    ]));
    for key in [
        "z_final",
        "x_final",
        "omega_final_inf",
        "rdot_final_inf",
        "status",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    let plan = &v["plan"];
    for key in ["a", "b", "x_tilde", "k", "omega_v", "omega_tilde", "T"] {
        assert!(plan.get(key).is_some(), "missing plan.{key}: {plan}");
    }
    let a = vec_of(&plan["a"]);
    assert!(
        (a[0] - 0.2965).abs() < 1e-4 && (a[3] - 0.1762).abs() < 1e-4,
        "{a:?}"
    );
    assert_eq!(vec_of(&plan["k"]), vec![4.0, 3.0, 2.0, 2.0]);
    assert!((plan["T"].as_f64().expect("T") - 4.0 * std::f64::consts::PI).abs() < 1e-12);
    let w = v["omega_final_inf"].as_f64().expect("number");
    assert!((w - 1.212e-5).abs() < 1e-8, "{w}");
}

#[test]
fn exact_plan_reaches_the_goal_and_resimulates() {
    let out = temp("exact.json");
    let o = run(&[
        "plan",
        "--model",
        "chaplygin-top",
        "-p",
        "g=0.5",
        "--method",
        "jacobian",
        "--xf=-1e-6,1e-6",
        "--x-tilde-3=-7e-7",
        "--json",
    ]);
    let v = json(&o);
    std::fs::write(&out, &o.stdout).expect("write plan");
    assert_eq!(v["status"], "converged", "{v}");
    assert!(v["endpoint_error"].as_f64().expect("error") <= 1e-9);
    assert!(
        v["control"]["coefficients"]
            .as_array()
            .expect("coefficients")
            .len()
            == 3
    );
    // Within the goal tolerance (1e-10 on the output error's norm).
    let x = vec_of(&v["x_final"]);
    assert!(
        (x[0] + 1e-6).abs() <= 1e-10 && (x[1] - 1e-6).abs() <= 1e-10,
        "{x:?}"
    );
    // Re-simulate the returned torques with `simulate --control`.
    let csv = temp("exact.csv");
    let s = json(&run(&[
        "simulate",
        "--model",
        "chaplygin-top",
        "-p",
        "g=0.5",
        "--control",
        out.to_str().expect("path"),
        "--trajectory",
        csv.to_str().expect("path"),
        "--json",
    ]));
    let z = vec_of(&s["z_final"]);
    let xs = vec_of(&s["x_final"]);
    assert!(z.iter().all(|v| v.abs() < 1e-9), "{z:?}");
    assert!(
        (xs[0] + 1e-6).abs() < 1e-9 && (xs[1] - 1e-6).abs() < 1e-9,
        "{xs:?}"
    );
    assert!(s["omega_final_inf"].as_f64().expect("w") < 1e-9);
    assert!(s["rdot_final_inf"].as_f64().expect("rdot") < 1e-9);
    let text = std::fs::read_to_string(&csv).expect("csv");
    let header = text.lines().next().expect("header");
    assert_eq!(
        header,
        "t,z1,z2,z3,x1,x2,w1,w2,w3,r1,r2,r3,rdot1,rdot2,rdot3,u1,u2,u3"
    );
    assert_eq!(text.lines().count(), 202, "200 samples + t = 0 + header");
}

#[test]
fn simulate_without_control_runs_the_perturbative_plan() {
    let v = json(&run(&[
        "simulate",
        "--model",
        "chaplygin-sphere",
        "--xf=-0.0025,0.0025",
        "--x-tilde-3=-0.00075",
        "--k",
        "2,3,4,4",
        "--json",
    ]));
    let x = vec_of(&v["x_final"]);
    assert!(
        (x[0] + 0.00274).abs() < 1e-5 && (x[1] - 0.00224).abs() < 1e-5,
        "{x:?}"
    );
    // The sphere's energy starts at 0 (rest) and ends small but positive.
    assert_eq!(v["energy_initial"].as_f64(), Some(0.0));
}

#[test]
fn text_output_names_the_method() {
    let o = run(&[
        "plan",
        "--model",
        "chaplygin-sphere",
        "--method",
        "perturbation",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("perturbative plan") && s.contains("z(T)"), "{s}");
}

#[test]
fn bad_chaplygin_input_is_a_clear_error() {
    // Non-positive-definite inertia: J below the rotors' share.
    assert_bad_input(
        &["plan", "--model", "chaplygin-sphere", "-p", "J=0.5"],
        "not positive definite",
    );
    assert_bad_input(
        &["plan", "--model", "chaplygin-sphere", "-p", "J=-1"],
        "parameter 'J'",
    );
    assert_bad_input(
        &["plan", "--model", "chaplygin-sphere", "--zf", "nan,0,0"],
        "not finite",
    );
    assert_bad_input(
        &["plan", "--model", "chaplygin-sphere", "--zf", "0.1,0"],
        "--zf has 2 entries",
    );
    assert_bad_input(
        &[
            "plan",
            "--model",
            "chaplygin-sphere",
            "--method",
            "perturbation",
            "--k",
            "3,3,2,2",
        ],
        "k1 != k2",
    );
    assert_bad_input(
        &["plan", "--model", "chaplygin-sphere", "--omega-v", "0"],
        "must be > 0",
    );
    assert_bad_input(
        &["plan", "--model", "chaplygin-sphere", "--task", "T01"],
        "from rest",
    );
    // Chaplygin options on another model, and the planner on another model.
    assert_bad_input(&["plan", "--zf", "0,0,0.1"], "Chaplygin");
    assert_bad_input(&["plan", "--method", "perturbation"], "Chaplygin");
    assert_bad_input(
        &[
            "simulate",
            "--model",
            "chaplygin-sphere",
            "--start",
            "2,0,0,0,0,0,0,0,0,0,0,0,0,0,0",
            "--coefficients",
            "0;0;0",
            "--basis",
            "piecewise-constant",
            "--segments",
            "1",
        ],
        "unit quaternion",
    );
}

#[test]
fn analyze_reports_the_papers_cases_with_their_numbers() {
    let cases: [(&[&str], &str, &str); 5] = [
        (&["--model", "chaplygin-sphere"], "controllable", "Sec. 5.1"),
        (
            &["--model", "chaplygin-top", "--actuators", "two-rotors"],
            "controllable",
            "Lemma 5.2",
        ),
        (
            &["--model", "chaplygin-sphere", "--actuators", "two-rotors"],
            "controllable",
            "Appendix 8.2",
        ),
        (
            &["--model", "chaplygin-top", "--actuators", "one-slider"],
            "not_controllable",
            "Lemma A.1",
        ),
        (
            &["--model", "chaplygin-top", "--actuators", "two-sliders"],
            "inconclusive",
            "Case 2",
        ),
    ];
    for (args, verdict, source) in cases {
        let mut all = vec!["analyze"];
        all.extend_from_slice(args);
        all.push("--json");
        let v = json(&run(&all));
        assert_eq!(v["verdict"], verdict, "{args:?}: {v}");
        assert!(
            v["source"].as_str().expect("source").contains(source),
            "{args:?}"
        );
        assert!(v["reason"].as_str().is_some_and(|r| !r.is_empty()));
    }
    // The Appendix determinant comes with its corrected closed form.
    let v = json(&run(&[
        "analyze",
        "--model",
        "chaplygin-sphere",
        "--actuators",
        "two-rotors",
        "--json",
    ]));
    let d = &v["fibre_determinant"];
    let (num, closed) = (
        d["numeric"].as_f64().expect("num"),
        d["closed_form"].as_f64().expect("closed"),
    );
    assert!(num != 0.0 && ((num - closed) / closed).abs() < 1e-10, "{d}");
    // A vertical slider passes Lemma A.1's necessary condition.
    let v = json(&run(&[
        "analyze",
        "--model",
        "chaplygin-top",
        "--actuators",
        "one-slider",
        "--slider-axis",
        "0,0,1",
        "--json",
    ]));
    assert_eq!(v["single_input"]["holds"], true, "{v}");
    assert_bad_input(
        &["analyze", "--model", "chaplygin-top", "--gamma-e", "1,0,0"],
        "not an equilibrium",
    );
    assert_bad_input(&["analyze", "--actuators", "two-rotors"], "Chaplygin");
}

#[test]
fn plots_show_each_quantity_on_its_own_scale() {
    let svg = temp("plan.svg");
    let o = run(&[
        "plan",
        "--model",
        "chaplygin-sphere",
        "--method",
        "perturbation",
        "--plot",
        svg.to_str().expect("path"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&svg).expect("svg");
    for caption in [
        "attitude z",
        "contact point x",
        "body angular velocity",
        "shape velocity",
        "actuator torques",
    ] {
        assert!(text.contains(caption), "missing panel '{caption}'");
    }
    let png = temp("sim.png");
    let o = run(&[
        "simulate",
        "--model",
        "chaplygin-top",
        "--plot",
        png.to_str().expect("path"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let img = image::open(&png).expect("png").to_rgb8();
    let drawn = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        img.height() > 1000 && drawn > img.len() / 3 / 50,
        "{drawn} drawn pixels"
    );
}

#[test]
fn two_rotors_are_planned_exactly_and_the_perturbative_planner_refuses() {
    // The sphere with two rotors is controllable (Appendix 8.2); the
    // perturbative planner of Sec. 6 needs three.
    let v = json(&run(&[
        "plan",
        "--model",
        "chaplygin-sphere-2rotors",
        "--xf=-0.0025,0.0025",
        "--json",
    ]));
    assert_eq!(v["status"], "converged", "{v}");
    assert!(v["endpoint_error"].as_f64().expect("error") <= 1e-9);
    assert_eq!(
        v["control"]["coefficients"].as_array().map(Vec::len),
        Some(2)
    );
    assert_bad_input(
        &[
            "plan",
            "--model",
            "chaplygin-sphere-2rotors",
            "--method",
            "perturbation",
        ],
        "three rotors",
    );
}

#[test]
fn report_puts_both_planners_side_by_side_in_one_page() {
    use base64::Engine;
    let dir = temp("report");
    let o = run(&[
        "report",
        "--model",
        "chaplygin-top",
        "-p",
        "g=0.5",
        "--xf=-1e-6,1e-6",
        "--x-tilde-3=-7e-7",
        "--output",
        dir.to_str().expect("path"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let html = std::fs::read_to_string(dir.join("index.html")).expect("page");
    for needle in [
        "perturbative (Sec. 6)",
        "exact (converged",
        "x = (-0.000001, 0.000001)",
        "nonholonomic report --model chaplygin-top --param g=0.5",
    ] {
        assert!(html.contains(needle), "missing '{needle}'");
    }
    // Three embedded images (two plots, one animation), each decodable.
    let images: Vec<&str> = html.split("base64,").skip(1).collect();
    assert_eq!(images.len(), 3);
    for chunk in images {
        let data = &chunk[..chunk.find('"').expect("end of the data URI")];
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(data)
            .expect("base64");
        let img = image::load_from_memory(&bytes).expect("an image");
        assert!(img.width() >= 900, "{}", img.width());
    }
    assert_bad_input(&["report", "--model", "unicycle"], "Chaplygin");
    assert_bad_input(&["report", "--zf", "0,0,0.1"], "Chaplygin");
}

#[test]
fn the_stage_one_family_is_an_option() {
    let v = json(&run(&[
        "plan",
        "--model",
        "chaplygin-top",
        "--method",
        "perturbation",
        "--family",
        "sphere",
        "--json",
    ]));
    assert_eq!(v["plan"]["family"], "sphere");
    let v = json(&run(&[
        "plan",
        "--model",
        "chaplygin-top",
        "--method",
        "perturbation",
        "--json",
    ]));
    assert_eq!(v["plan"]["family"], "top");
    assert_bad_input(&["plan", "--family", "top"], "Chaplygin");
}

#[test]
fn a_maneuver_too_large_for_the_perturbative_planner_is_flagged() {
    // Outside the planner's range: status `inaccurate`, exit 1 (ran but did
    // not reach the goal), with the warning in the message.
    let o = run(&[
        "plan",
        "--model",
        "chaplygin-sphere",
        "--method",
        "perturbation",
        "--xf",
        "10,10",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["status"], "inaccurate");
    assert!(
        v["message"]
            .as_str()
            .expect("message")
            .starts_with("warning:"),
        "{v}"
    );
    let v = json(&run(&[
        "plan",
        "--model",
        "chaplygin-sphere",
        "--method",
        "perturbation",
        "--x-tilde-3",
        "0",
        "--json",
    ]));
    assert!(
        !v["message"].as_str().expect("message").contains("warning"),
        "{v}"
    );
}

#[test]
fn a_chaplygin_model_file_plans_like_the_built_in_model() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/chaplygin-top.toml"
    );
    let args = |model: &'static str| {
        vec![
            "plan",
            "--model",
            model,
            "-p",
            "g=0.5",
            "--method",
            "perturbation",
            "--xf=-1e-6,1e-6",
            "--x-tilde-3=-7e-7",
            "--json",
        ]
    };
    let (f, b) = (json(&run(&args(file))), json(&run(&args("chaplygin-top"))));
    assert_eq!(f["z_final"], b["z_final"]);
    assert_eq!(f["plan"]["b"], b["plan"]["b"]);
    let o = run(&["check-model", file]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("Chaplygin top with 3 rotors is valid"));
    let bad = temp("bad-ball.toml");
    std::fs::write(
        &bad,
        "[chaplygin]\nradius = 1.0\nmass = 2.0\ninertia = [[0.5,0,0],[0,0.5,0],[0,0,0.5]]\n\
         [[chaplygin.rotor]]\ncolumn = [1.0, 0, 0]\ninertia = 1.0\n",
    )
    .expect("write");
    assert_bad_input(
        &["plan", "--model", bad.to_str().expect("path")],
        "not positive definite",
    );
}
