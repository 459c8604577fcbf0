//! Models read from TOML files agree with the compiled ones, and bad files
//! give clear errors.

use nonholonomic::analysis::{Field, eval_field};
use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{PlanStatus, PlannerOptions, plan};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{Model, build, default_task};
use nonholonomic_models::{FileModel, FileModelError, ModelError};

const EXAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/models");

/// (file, compiled model name)
const PAIRS: [(&str, &str); 5] = [
    ("unicycle.toml", "unicycle"),
    ("brockett.toml", "brockett"),
    ("kinematic-car.toml", "kinematic-car"),
    ("chained-form.toml", "chained-form"),
    ("src-manipulator.toml", "src-manipulator"),
];

fn path(file: &str) -> String {
    format!("{EXAMPLES}/{file}")
}

fn fourier(nh: usize, t: f64, nu: usize) -> Parametrization {
    Parametrization::new(
        BasisSpec::Fourier { harmonics: nh }
            .build(t)
            .expect("basis"),
        nu,
    )
}

/// A deterministic pseudo-random sequence in [-1.5, 1.5).
fn points(n: usize, count: usize) -> Vec<Vec<f64>> {
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..count)
        .map(|_| {
            (0..n)
                .map(|_| {
                    s = s
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    ((s >> 11) as f64 / (1u64 << 53) as f64) * 3.0 - 1.5
                })
                .collect()
        })
        .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn pair(file: &str, name: &str) -> (Model, Model) {
    let f = build(&path(file), &[]).expect("file model");
    let c = build(name, &[]).expect("compiled model");
    (f, c)
}

#[test]
fn file_models_match_compiled_fields_and_metadata() {
    for (file, name) in PAIRS {
        let (fm, cm) = pair(file, name);
        assert_eq!(fm.nx(), cm.nx(), "{file}");
        assert_eq!(fm.nu(), cm.nu(), "{file}");
        assert_eq!(fm.state_names(), cm.state_names(), "{file}");
        assert_eq!(fm.is_driftless(), cm.is_driftless(), "{file}");
        for i in 0..cm.nx() {
            assert_eq!(fm.is_angle(i), cm.is_angle(i), "{file}: angle {i}");
            assert_eq!(fm.depends_on(i), cm.depends_on(i), "{file}: depends_on {i}");
        }
        for j in 0..cm.nu() {
            assert_eq!(fm.direct_input(j), cm.direct_input(j), "{file}: input {j}");
        }
        let (n, m) = (cm.nx(), cm.nu());
        for q in points(n, 50) {
            let (mut f1, mut g1) = (vec![0.0; n], vec![0.0; n * m]);
            let (mut f2, mut g2) = (vec![0.0; n], vec![0.0; n * m]);
            fm.fields(&q, &mut f1, &mut g1);
            cm.fields(&q, &mut f2, &mut g2);
            assert!(max_diff(&f1, &f2) <= 1e-12, "{file}: f at {q:?}");
            assert!(max_diff(&g1, &g2) <= 1e-12, "{file}: g at {q:?}");
        }
    }
}

#[test]
fn file_models_match_compiled_lie_brackets() {
    let g1 = Field::Input(0);
    let g2 = Field::Input(1);
    let fields = [
        Field::bracket(g1.clone(), g2.clone()),
        Field::bracket(g1.clone(), Field::bracket(g1.clone(), g2.clone())),
        Field::bracket(g2.clone(), Field::bracket(g1.clone(), g2.clone())),
        Field::bracket(
            g1.clone(),
            Field::bracket(g1.clone(), Field::bracket(g1.clone(), g2.clone())),
        ),
    ];
    for (file, name) in PAIRS {
        let (fm, cm) = pair(file, name);
        for q in points(cm.nx(), 10) {
            for field in &fields {
                let a = eval_field(&fm, field, &q).expect("bracket of the file model");
                let b = eval_field(&cm, field, &q).expect("bracket of the compiled model");
                let scale = b.iter().map(|x| x.abs()).fold(1.0, f64::max);
                assert!(
                    max_diff(&a, &b) <= 1e-12 * scale,
                    "{file}: {field:?} at {q:?}: {a:?} vs {b:?}"
                );
            }
        }
    }
}

#[test]
fn file_models_plan_like_compiled() {
    for (file, name) in PAIRS {
        let (fm, cm) = pair(file, name);
        let ft = default_task(&path(file)).expect("file task");
        let ct = default_task(name).expect("compiled task");
        assert_eq!(ft.task, ct.task, "{file}");
        let p = fourier(2, ct.task.horizon, cm.nu());
        let opts = PlannerOptions::default();
        let rf = plan(&fm, &ft.task, &p, &opts).expect("plan file model");
        let rc = plan(&cm, &ct.task, &p, &opts).expect("plan compiled model");
        assert_eq!(rf.status, rc.status, "{file}");
        assert_eq!(rf.status, PlanStatus::Converged, "{file}: {}", rf.message);
        assert!(
            rf.endpoint_error <= 1e-10,
            "{file}: {:e}",
            rf.endpoint_error
        );
        let d = max_diff(&rf.lambda, &rc.lambda);
        assert!(d <= 1e-12, "{file}: final lambda differs by {d:e}");
    }
}

#[test]
fn parameter_overrides_match_compiled() {
    let fm = build(&path("kinematic-car.toml"), &[("L".into(), 2.5)]).expect("file");
    let cm = build("kinematic-car", &[("L".into(), 2.5)]).expect("compiled");
    let src_f = build(&path("src-manipulator.toml"), &[("p3".into(), 0.2)]).expect("file");
    let src_c = build("src-manipulator", &[("p3".into(), 0.2)]).expect("compiled");
    assert!(!src_f.is_driftless());
    for (a, b) in [(&fm, &cm), (&src_f, &src_c)] {
        let (n, m) = (b.nx(), b.nu());
        for q in points(n, 20) {
            let (mut f1, mut g1) = (vec![0.0; n], vec![0.0; n * m]);
            let (mut f2, mut g2) = (vec![0.0; n], vec![0.0; n * m]);
            a.fields(&q, &mut f1, &mut g1);
            b.fields(&q, &mut f2, &mut g2);
            assert!(max_diff(&f1, &f2) <= 1e-12);
            assert!(max_diff(&g1, &g2) <= 1e-12);
        }
    }
    let err = build(&path("kinematic-car.toml"), &[("W".into(), 1.0)]).expect_err("unknown");
    assert!(err.to_string().contains("no parameter 'W'"), "{err}");
    assert!(err.to_string().contains("L"), "{err}");
    let err = build(&path("kinematic-car.toml"), &[("L".into(), f64::NAN)]).expect_err("nan");
    assert!(err.to_string().contains("finite"), "{err}");
}

const GOOD: &str = r#"
name = "test"
[[state]]
name = "x"
[[state]]
name = "y"
[[input]]
name = "u"
[params]
k = 2.0
[fields]
g = [["1"], ["k*x"]]
[task]
start = [0, 0]
goal = [1, 1]
"#;

fn error(text: &str) -> String {
    let e = FileModel::from_str(text, "bad.toml").expect_err("should be rejected");
    e.to_string()
}

#[test]
fn the_minimal_good_file_loads() {
    let m = FileModel::from_str(GOOD, "good.toml").expect("good file");
    assert_eq!(m.nx(), 2);
    assert_eq!(m.params(), vec![("k".to_string(), 2.0)]);
    assert_eq!(m.task().expect("task").horizon, 1.0);
    let (mut f, mut g) = ([9.0; 2], [0.0; 2]);
    m.fields(&[3.0, 0.0], &mut f, &mut g);
    assert_eq!((f, g), ([0.0; 2], [1.0, 6.0]));
}

#[test]
fn toml_syntax_errors_give_line_and_column() {
    let e = FileModel::from_str("name = \"x\"\n[[state]\nname = \"y\"\n", "bad.toml")
        .expect_err("syntax");
    match &e {
        FileModelError::Syntax { line, column, .. } => {
            assert_eq!(*line, 2, "{e}");
            assert!(*column >= 1, "{e}");
        }
        other => panic!("expected a syntax error, got {other:?}"),
    }
    assert!(e.to_string().starts_with("bad.toml:2:"), "{e}");
    // A wrong shape (missing table) is reported the same way.
    let e = error("name = \"x\"\n");
    assert!(e.contains("bad.toml:"), "{e}");
    assert!(e.contains("state"), "{e}");
}

#[test]
fn unknown_symbols_list_the_known_ones() {
    let e = error(&GOOD.replace("k*x", "k*z"));
    assert!(e.contains("unknown symbol 'z'"), "{e}");
    assert!(e.contains("fields.g[1][0]"), "{e}");
    assert!(e.contains("x, y, k"), "{e}");
    // An input is not a variable of the fields.
    let e = error(&GOOD.replace("k*x", "u"));
    assert!(e.contains("unknown symbol 'u'"), "{e}");
    // Expressions may only use the ones above them.
    let text = GOOD.replace("[fields]", "[expressions]\na = \"b\"\nb = \"x\"\n[fields]");
    let e = error(&text);
    assert!(
        e.contains("expression 'a'") && e.contains("unknown symbol 'b'"),
        "{e}"
    );
}

#[test]
fn wrong_field_sizes_say_which() {
    let e = error(&GOOD.replace("[fields]", "[fields]\nf = [\"0\"]"));
    assert!(
        e.contains("fields.f has 1 entries") && e.contains("2 states"),
        "{e}"
    );
    let e = error(&GOOD.replace("[\"k*x\"]", "[\"k*x\", \"0\"]"));
    assert!(e.contains("fields.g row 1") && e.contains("'y'"), "{e}");
    assert!(e.contains("2 entries") && e.contains("1 inputs"), "{e}");
    let e = error(&GOOD.replace("g = [[\"1\"], [\"k*x\"]]", "g = [[\"1\"]]"));
    assert!(e.contains("fields.g has 1 rows"), "{e}");
    let e = error(&GOOD.replace("goal = [1, 1]", "goal = [1]"));
    assert!(e.contains("task.goal has 1 entries"), "{e}");
}

#[test]
fn duplicate_and_reserved_names_are_rejected() {
    let e = error(&GOOD.replace("name = \"y\"", "name = \"x\""));
    assert!(e.contains("duplicate name 'x'"), "{e}");
    let e = error(&GOOD.replace("k = 2.0", "x = 2.0"));
    assert!(
        e.contains("duplicate name 'x'") && e.contains("parameter"),
        "{e}"
    );
    let e = error(&GOOD.replace("name = \"u\"", "name = \"k\""));
    assert!(
        e.contains("duplicate name 'k'") && e.contains("input"),
        "{e}"
    );
    let e = error(&GOOD.replace("name = \"y\"", "name = \"sin\""));
    assert!(e.contains("reserved"), "{e}");
}

#[test]
fn non_finite_parameters_are_rejected() {
    let e = error(&GOOD.replace("k = 2.0", "k = nan"));
    assert!(
        e.contains("parameter 'k'") && e.contains("not finite"),
        "{e}"
    );
    let e = error(&GOOD.replace("k = 2.0", "k = inf"));
    assert!(e.contains("not finite"), "{e}");
    let e = error(&GOOD.replace("k = 2.0", "k = \"two\""));
    assert!(e.contains("must be a number"), "{e}");
}

#[test]
fn nan_at_the_task_start_is_reported_where_the_model_is_used() {
    // The file loads (a start elsewhere may be regular), and the point where
    // an expression is undefined is named with the expression.
    let m = FileModel::from_str(&GOOD.replace("k*x", "sqrt(x - 1)"), "bad.toml").expect("loads");
    let e = m
        .check_defined_at(&[0.0, 0.0])
        .expect_err("undefined at x = 0")
        .to_string();
    assert!(e.contains("fields.g[1][0]") && e.contains("NaN"), "{e}");
    assert!(m.check_defined_at(&[2.0, 0.0]).is_ok());
    let text = GOOD.replace("[fields]", "[expressions]\nr = \"ln(x)\"\n[fields]");
    let m = FileModel::from_str(&text.replace("k*x", "r"), "bad.toml").expect("loads");
    let e = m
        .check_defined_at(&[0.0, 0.0])
        .expect_err("ln(0)")
        .to_string();
    assert!(e.contains("expression 'r'"), "{e}");
}

#[test]
fn expression_syntax_errors_are_reported() {
    let e = error(&GOOD.replace("k*x", "k*(x"));
    assert!(
        e.contains("fields.g[1][0]") && e.contains("does not parse"),
        "{e}"
    );
}

#[test]
fn missing_files_are_reported() {
    let e = build("/nonexistent/model.toml", &[]).expect_err("missing");
    assert!(
        matches!(e, ModelError::File(FileModelError::Io { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("/nonexistent/model.toml"), "{e}");
}

#[test]
fn literals_powers_and_functions_evaluate() {
    let text = GOOD.replace(
        "k*x",
        "1.5e-1*x^2 + 2^0.5 + exp(ln(2)) + abs(-3) - -(x^3) + tan(0) + pi - pi",
    );
    let m = FileModel::from_str(&text, "t.toml").expect("file");
    let (mut f, mut g) = ([0.0_f64; 2], [0.0_f64; 2]);
    m.fields(&[2.0, 0.0], &mut f, &mut g);
    let want = 0.15 * 4.0 + 2f64.sqrt() + 2.0 + 3.0 + 8.0;
    assert!((g[1] - want).abs() < 1e-12, "{} vs {want}", g[1]);
}

#[test]
fn names_containing_function_names_are_variables() {
    let text = GOOD
        .replace("name = \"x\"", "name = \"cost\"")
        .replace("name = \"y\"", "name = \"pix\"")
        .replace("k = 2.0", "sinh_k = 2.0")
        .replace("k*x", "sinh_k*cost + exp(pix)");
    let m = FileModel::from_str(&text, "t.toml").expect("file");
    let (mut f, mut g) = ([0.0; 2], [0.0; 2]);
    m.fields(&[3.0, 0.5], &mut f, &mut g);
    assert!((g[1] - (6.0 + 0.5f64.exp())).abs() < 1e-12, "{}", g[1]);
}

#[test]
fn oversized_or_deeply_nested_files_are_refused() {
    let deep = format!(
        "name = \"d\"\n[[state]]\nname = \"x\"\n[[input]]\nname = \"u\"\n[fields]\ng = [[\"{}x{}\"]]\n",
        "(".repeat(200),
        ")".repeat(200)
    );
    let e = FileModel::from_str(&deep, "deep.toml").expect_err("too deep");
    assert!(e.to_string().contains("nested 200 deep"), "{e}");
    let big = format!("# {}\n", "x".repeat(2 << 20));
    let e = FileModel::from_str(&big, "big.toml").expect_err("too big");
    assert!(e.to_string().contains("limited to"), "{e}");
}

#[test]
fn the_pfaffian_constraint_21_gives_form_27() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/models/src-manipulator-pfaffian.toml"
    );
    for p3 in [0.0, 0.2, -0.3] {
        let file = build(path, &[("p3".into(), p3)]).expect("file model");
        let compiled = build("src-manipulator", &[("p3".into(), p3)]).expect("model");
        assert_eq!(file.is_driftless(), compiled.is_driftless() || p3 == 0.0);
        let mut seed = 7u64;
        for _ in 0..50 {
            let mut r = || {
                seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
            };
            let q = [r(), r(), r()];
            let (mut f1, mut g1, mut f2, mut g2) = ([0.0; 3], [0.0; 6], [0.0; 3], [0.0; 6]);
            file.fields(&q, &mut f1, &mut g1);
            compiled.fields(&q, &mut f2, &mut g2);
            for (a, b) in f1.iter().chain(&g1).zip(f2.iter().chain(&g2)) {
                assert!((a - b).abs() <= 1e-12, "p3 = {p3}: {a} vs {b} at {q:?}");
            }
            let v1 = eval_field(&file, &Field::bracket(Field::Input(0), Field::Input(1)), &q)
                .expect("bracket");
            let v2 = eval_field(
                &compiled,
                &Field::bracket(Field::Input(0), Field::Input(1)),
                &q,
            )
            .expect("bracket");
            for (a, b) in v1.iter().zip(&v2) {
                assert!((a - b).abs() <= 1e-12, "[g1, g2]: {a} vs {b}");
            }
        }
    }
}

#[test]
fn bad_constraints_are_clear_errors() {
    let base =
        "name = \"k\"\n[[state]]\nname = \"x\"\n[[state]]\nname = \"y\"\n[[input]]\nname = \"u\"\n";
    let cases = [
        (
            "[constraints]\na = [[\"1\", \"0\"]]\ncontrols = [\"x\"]\n[task]\nstart = [0, 0]\ngoal = [1, 0]\n",
            "singular",
        ),
        (
            "[constraints]\na = [[\"1\", \"1\"]]\ncontrols = [\"z\"]\n",
            "'z' is not a state",
        ),
        (
            "[constraints]\na = [[\"1\", \"1\"], [\"1\", \"0\"]]\ncontrols = [\"x\"]\n",
            "need 1 constraint rows",
        ),
        (
            "[constraints]\na = [[\"1\"]]\ncontrols = [\"x\"]\n",
            "row 0 has 1 entries",
        ),
        ("", "missing [fields]"),
        (
            "[fields]\ng = [[\"1\"], [\"0\"]]\n[constraints]\na = [[\"1\", \"1\"]]\ncontrols = [\"x\"]\n",
            "not both",
        ),
    ];
    for (tail, needle) in cases {
        let e = FileModel::from_str(&format!("{base}{tail}"), "k.toml").expect_err("invalid");
        assert!(e.to_string().contains(needle), "{tail}: {e}");
    }
    // A well-posed one: x·x' − y' = 0 with x' = u gives y' = x u.
    let ok = format!("{base}[constraints]\na = [[\"x\", \"-1\"]]\ncontrols = [\"x\"]\n");
    let m = FileModel::from_str(&ok, "k.toml").expect("valid");
    let (mut f, mut g) = ([0.0_f64; 2], [0.0_f64; 2]);
    m.fields(&[2.0, 0.0], &mut f, &mut g);
    assert!(
        (g[0] - 1.0).abs() < 1e-15 && (g[1] - 2.0).abs() < 1e-15,
        "{g:?}"
    );
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config { cases: 400, ..Default::default() })]
    /// Mutated example files (bytes deleted, replaced or inserted) never make
    /// the loader panic; whatever loads also evaluates without panicking.
    #[test]
    fn mutated_model_files_never_panic(
        which in 0usize..6,
        edits in proptest::collection::vec((0usize..4000, 0u8..128, 0u8..3), 1..12),
    ) {
        let files = ["unicycle", "brockett", "kinematic-car", "chained-form", "src-manipulator", "src-manipulator-pfaffian"];
        let path = format!("{}/../../examples/models/{}.toml", env!("CARGO_MANIFEST_DIR"), files[which]);
        let mut bytes = std::fs::read(path).expect("example");
        for (pos, byte, kind) in edits {
            let at = pos % (bytes.len() + 1);
            match kind {
                0 if at < bytes.len() => { bytes.remove(at); }
                1 if at < bytes.len() => bytes[at] = byte,
                _ => bytes.insert(at, byte),
            }
        }
        if let Ok(text) = String::from_utf8(bytes)
            && let Ok(m) = FileModel::from_str(&text, "mutated.toml")
        {
            let n = m.nx();
            let (mut f, mut g) = (vec![0.0; n], vec![0.0; n * m.nu()]);
            m.fields(&vec![0.3; n], &mut f, &mut g);
        }
    }
}

/// The Chaplygin example files load through the same registry path as every
/// model file, equal the built-in bodies, and evaluate identically.
#[test]
fn chaplygin_files_equal_the_built_in_models() {
    use nonholonomic_models::chaplygin::ChaplyginParams;
    let path = format!("{EXAMPLES}/chaplygin-top.toml");
    let file = build(&path, &[("g".into(), 0.5)]).expect("chaplygin file");
    let builtin = build("chaplygin-top", &[("g".into(), 0.5)]).expect("built in");
    let (Model::Chaplygin(f), Model::Chaplygin(b)) = (&file, &builtin) else {
        panic!("both are Chaplygin models");
    };
    assert_eq!(f.params(), b.params());
    assert_eq!(
        f.params(),
        &ChaplyginParams {
            gravity: 0.5,
            ..ChaplyginParams::paper_top()
        }
    );
    let n = file.nx();
    let (mut f1, mut g1, mut f2, mut g2) = (
        vec![0.0; n],
        vec![0.0; n * 3],
        vec![0.0; n],
        vec![0.0; n * 3],
    );
    let q: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 + 1.0).sin()).collect();
    file.fields(&q, &mut f1, &mut g1);
    builtin.fields(&q, &mut f2, &mut g2);
    assert_eq!((f1, g1), (f2, g2));
    // The sliders example is a valid two-slider top; other parameters than g
    // are an error naming the one allowed.
    let sliders = build(&format!("{EXAMPLES}/chaplygin-sliders.toml"), &[]).expect("sliders");
    assert_eq!((sliders.nx(), sliders.nu()), (13, 2));
    let e = build(&path, &[("J".into(), 3.0)]).expect_err("J is not a file parameter");
    assert!(e.to_string().contains("--param g=VALUE"), "{e}");
}

/// `GOOD` with `g[1][0]` replaced by `expr`.
fn with_entry(expr: &str) -> String {
    GOOD.replace("k*x", expr)
}

#[test]
fn expression_errors_are_one_line_naming_entry_column_found_and_expected() {
    let e = error(&with_entry("cos(x) +* 2"));
    assert_eq!(
        e,
        "bad.toml: fields.g[1][0] = \"cos(x) +* 2\" does not parse: column 9: found '*', \
         expected a number, a name, a function, '(' or a sign"
    );
    let e = error(&with_entry("foo(x)"));
    assert!(
        e.contains("fields.g[1][0]")
            && e.contains("column 1: unknown function 'foo'; the functions are sin, cos, tan"),
        "{e}"
    );
    let e = error(&with_entry("x + (y"));
    assert!(
        e.contains("column 5: found '(' without a matching ')'"),
        "{e}"
    );
    let e = error(&with_entry("x + y)"));
    assert!(
        e.contains("column 6: found ')' without a matching '('"),
        "{e}"
    );
    let e = error(&with_entry(""));
    assert!(e.contains("fields.g[1][0]") && e.contains("empty"), "{e}");
    // An unknown name lists the states, parameters and expressions in scope,
    // and says that an input is not a variable.
    let e = error(&with_entry("2*u"));
    assert!(
        e.contains("unknown symbol 'u' (column 3); known symbols here: x, y, k")
            && e.contains("'u' is an input"),
        "{e}"
    );
    let text = GOOD.replace("[fields]", "[expressions]\nr = \"x +* y\"\n[fields]");
    let e = error(&text);
    assert!(e.contains("expression 'r' = \"x +* y\""), "{e}");
    for e in [
        error(&with_entry("cos(x) +* 2")),
        error(&with_entry("foo(x)")),
        error(&with_entry("2*u")),
    ] {
        assert!(!e.contains('\n') && !e.contains("0x"), "{e}");
    }
}

#[test]
fn deep_nesting_in_a_file_is_an_error() {
    let minus = with_entry(&format!("{}x", "-".repeat(100_000)));
    let e = error(&minus);
    assert!(
        e.contains("fields.g[1][0]") && e.contains("nested more than"),
        "{e}"
    );
    // A long expression is shown cut around the column.
    assert!(e.len() < 400, "{}", e.len());
    let parens = with_entry(&format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000)));
    assert!(error(&parens).contains("nested 100000 deep"));
}

/// A model whose `[expressions]` are `count` named expressions, each using
/// the one before.
fn chained(count: usize) -> String {
    let mut text = String::from(
        "name = \"chain\"\n[[state]]\nname = \"x\"\n[[state]]\nname = \"y\"\n[[input]]\nname = \"u\"\n[expressions]\ne0 = \"x\"\n",
    );
    for i in 1..count {
        text.push_str(&format!("e{i} = \"0.5*e{}+y\"\n", i - 1));
    }
    text.push_str(&format!("[fields]\ng = [[\"1\"], [\"e{}\"]]\n", count - 1));
    text
}

#[test]
fn a_file_of_40000_chained_expressions_compiles_to_a_linear_tape() {
    let text = chained(40_000);
    assert!(text.len() < 1 << 20);
    let m = FileModel::from_str(&text, "chain.toml").expect("loads");
    // Two instructions per expression: each is used, not re-expanded.
    assert_eq!(m.instruction_count(), 2 * 39_999);
    let small = FileModel::from_str(&chained(4_000), "chain.toml").expect("loads");
    assert_eq!(small.instruction_count(), 2 * 3_999);
    let (mut f, mut g) = ([0.0_f64; 2], [0.0_f64; 2]);
    m.fields(&[1.0, 1.0], &mut f, &mut g);
    // e_k → 0.5 e + 1 converges to 2.
    assert!((g[1] - 2.0).abs() < 1e-12, "{}", g[1]);
    assert!(m.depends_on(0) && m.depends_on(1));
}

#[test]
fn an_800_kb_expression_loads_and_evaluates() {
    let terms: Vec<String> = (0..57_000)
        .map(|i| format!("sin(x*{})*y", i % 97 + 1))
        .collect();
    let expr = terms.join(" + ");
    assert!(expr.len() > 780_000, "{}", expr.len());
    let m = FileModel::from_str(&with_entry(&expr), "big.toml").expect("loads");
    // 97 distinct x*c and sin, then per term one product and one sum.
    assert!(
        m.instruction_count() <= 2 * 97 + 2 * 57_000,
        "{}",
        m.instruction_count()
    );
    let (mut f, mut g) = ([0.0_f64; 2], [0.0_f64; 2]);
    m.fields(&[0.5, 2.0], &mut f, &mut g);
    let want: f64 = (0..57_000)
        .map(|i| (0.5 * f64::from(i % 97 + 1)).sin() * 2.0)
        .sum();
    assert!(
        (g[1] - want).abs() < 1e-8 * want.abs().max(1.0),
        "{} vs {want}",
        g[1]
    );
}

#[test]
fn derived_flags_follow_the_expressions() {
    // G row 0 is e_1 through a named constant, row 1 reads x only through an
    // expression; f is 0 at p = 0, so the model is driftless there.
    let text = "name = \"f\"\n[[state]]\nname = \"x\"\n[[state]]\nname = \"y\"\n[[input]]\nname = \"u\"\n\
                [params]\np = 0.0\n[expressions]\none = \"2 - 1\"\nr = \"sin(x)\"\n\
                [fields]\nf = [\"0\", \"p*cos(x)\"]\ng = [[\"one\"], [\"r\"]]\n";
    let m = FileModel::from_str(text, "f.toml").expect("loads");
    assert!(m.is_driftless());
    assert_eq!(m.direct_input(0), Some(0));
    assert!(m.depends_on(0) && !m.depends_on(1));
    let m = m.with_params(&[("p".into(), 0.5)]).expect("p");
    assert!(!m.is_driftless());
    assert_eq!(m.direct_input(0), Some(0));
}

#[test]
fn sqrt_at_zero_is_reported_undefined_by_the_brackets() {
    let m = FileModel::from_str(&with_entry("sqrt(x)"), "s.toml").expect("loads");
    let e = eval_field(
        &m,
        &Field::bracket(Field::Input(0), Field::Input(0)),
        &[0.0, 0.0],
    );
    assert!(
        matches!(e, Err(nonholonomic::Error::Undefined { .. })),
        "{e:?}"
    );
}
