//! End-to-end tests of `animate --model chaplygin-sphere|chaplygin-top`:
//! GIF frames and size, drawn pixels, the SVG picture, exit codes.

use std::path::PathBuf;
use std::process::{Command, Output};

use image::AnimationDecoder;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nonholonomic"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nh-chaplygin-animate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Exit code 2, an `error:` line naming `needle`, and no panic.
fn assert_bad_input(args: &[&str], needle: &str) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.starts_with("error:"), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: no '{needle}' in {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
}

/// The fraction of pixels that differ from the most common colour.
fn non_background_fraction(img: &image::RgbaImage) -> f64 {
    let mut counts = std::collections::HashMap::new();
    for p in img.pixels() {
        *counts.entry(p.0).or_insert(0usize) += 1;
    }
    let background = counts.values().copied().max().unwrap_or(0);
    1.0 - background as f64 / (img.width() * img.height()) as f64
}

fn gif_frames(path: &std::path::Path) -> Vec<image::Frame> {
    let file = std::fs::File::open(path).expect("the GIF exists");
    image::codecs::gif::GifDecoder::new(file)
        .expect("a GIF")
        .into_frames()
        .collect_frames()
        .expect("decodable frames")
}

/// The frame size of the Chaplygin animations.
const SIZE: (u32, u32) = (1000, 780);

#[test]
fn the_sphere_maneuver_is_a_gif_with_the_asked_frames() {
    let gif = temp("sphere.gif");
    let o = run(&[
        "animate",
        "--model",
        "chaplygin-sphere",
        "--frames",
        "12",
        "--output",
        gif.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("wrote 12 frames") && out.contains("perturbative plan"),
        "{out}"
    );
    // The default maneuver turns by |z| ≈ 0.12 rad at most: drawn ×5.
    assert!(out.contains("magnified ×5"), "{out}");
    let frames = gif_frames(&gif);
    assert_eq!(frames.len(), 12);
    for f in &frames {
        assert_eq!(
            (f.buffer().width(), f.buffer().height()),
            SIZE,
            "every frame has the frame size"
        );
    }
    let (first, mid, last) = (frames[0].buffer(), frames[6].buffer(), frames[11].buffer());
    for f in [first, mid, last] {
        let drawn = non_background_fraction(f);
        assert!(drawn > 0.05, "only {drawn} of the pixels are drawn");
    }
    // The ball moves and turns: the frames differ.
    assert_ne!(first.as_raw(), mid.as_raw());
    assert_ne!(mid.as_raw(), last.as_raw());
}

#[test]
fn the_top_animates_an_exact_plan_with_maneuver_options() {
    let gif = temp("top.gif");
    let o = run(&[
        "animate",
        "--model",
        "chaplygin-top",
        "-p",
        "g=0.5",
        "--method",
        "jacobian",
        "--zf",
        "0,0,0.05",
        "--frames",
        "5",
        "-o",
        gif.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("wrote 5 frames") && out.contains("exact plan (converged"),
        "{out}"
    );
    // |zf| = 0.05 rad: the largest magnification with M·|z| ≤ 1 rad is 20.
    assert!(out.contains("magnified ×20"), "{out}");
    let frames = gif_frames(&gif);
    assert_eq!(frames.len(), 5);
    let last = frames[4].buffer();
    assert_eq!((last.width(), last.height()), SIZE);
    assert!(non_background_fraction(last) > 0.05);
    assert_ne!(frames[0].buffer().as_raw(), last.as_raw());
}

#[test]
fn the_svg_is_one_labelled_picture_of_the_whole_motion() {
    let svg = temp("sphere.svg");
    let o = run(&[
        "animate",
        "--model",
        "chaplygin-sphere",
        "--xf",
        "0.001,0",
        "--zf",
        "0,0,0",
        "--output",
        svg.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("one picture of the whole motion"));
    let text = std::fs::read_to_string(&svg).expect("svg");
    assert!(
        text.starts_with("<svg") || text.contains("<svg"),
        "not an SVG"
    );
    for needle in [
        "the whole motion",
        "rotation magnified",
        "Contact point x(t)",
        "goal xf",
        "start x(0)",
        "z [mrad]",
        "xf = (0.001, 0) m",
    ] {
        assert!(text.contains(needle), "the SVG lacks '{needle}'");
    }
    assert!(text.contains("<polyline") || text.contains("<path"));
}

#[test]
fn bad_animation_requests_exit_2() {
    let sphere = ["animate", "--model", "chaplygin-sphere"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        sphere.iter().chain(extra).copied().collect()
    };
    assert_bad_input(
        &with(&["--output", "/tmp/ball.mp4"]),
        "give a file name ending in .gif or .svg",
    );
    assert_bad_input(&with(&["--output", "/tmp/ball.png"]), ".gif or .svg");
    assert_bad_input(&with(&["--frames", "1"]), "--frames");
    assert_bad_input(&with(&["--task", "T01"]), "--zf");
    assert_bad_input(&with(&["--zf", "0.1,0.2"]), "--zf");
    assert_bad_input(&with(&["--k", "1,2,3,4"]), "--k");
    assert_bad_input(&with(&["--initial", "zero"]), "--method jacobian");
    assert_bad_input(
        &["animate", "--model", "src-manipulator", "--zf", "0,0,0.1"],
        "Chaplygin",
    );
    assert_bad_input(&["animate", "--method", "perturbation"], "Chaplygin");
}
