//! The figure module: every kind of figure, drawn from realistic data, gives a PNG of the right size that is not
//! blank and a self-contained SVG carrying its title, axis labels and legend as text; the same call twice gives the
//! same bytes; bad data (empty, NaN, a single point, equal values) still draws; an unwritable path is an error that
//! names the file; a symlink planted where a figure goes is replaced, its target left alone.
//!
//! `CTRLGRAPH_KEEP_FIGURES=1 cargo test -p ctrlgraph --test figures -- --nocapture` keeps the files and prints where.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use ctrlgraph::campaign::figures::{self, Series, Series3};

const CONTROLLERS: [&str; 4] = ["RLQR", "LQR", "PID", "FL"];

/// A fresh folder for one test, under the system's temp dir.
struct OutDir(PathBuf);

impl OutDir {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir()
            .join(format!("ctrlgraph-figures-{}", std::process::id()))
            .join(test);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        OutDir(dir)
    }
    fn stem(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if std::env::var_os("CTRLGRAPH_KEEP_FIGURES").is_some() {
            println!("figures kept in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
            // The per-process folder goes with its last test.
            if let Some(parent) = self.0.parent() {
                let _ = std::fs::remove_dir(parent);
            }
        }
    }
}

/// Two laps of the paper's circle (radius 1 m, 1 m up, 25 s), tracked with a controller-dependent wobble.
fn trajectory(controller: usize) -> Vec<(f64, f64, f64, f64)> {
    let k = controller as f64 + 1.0;
    (0..2500)
        .map(|i| {
            let t = i as f64 * 0.01;
            let a = 2.0 * PI * t / 12.5;
            let wobble = 0.02 * k * (1.0 + 0.5 * (3.0 * t + k).sin());
            let r = 1.0 + wobble * (0.7 * t).sin();
            (
                t,
                r * a.cos(),
                r * a.sin(),
                1.0 + 0.01 * k * (1.3 * t + k).sin(),
            )
        })
        .collect()
}

fn reference(t: f64) -> (f64, f64, f64) {
    let a = 2.0 * PI * t / 12.5;
    (a.cos(), a.sin(), 1.0)
}

fn error_series() -> Vec<Series> {
    (0..CONTROLLERS.len())
        .map(|c| Series {
            label: CONTROLLERS[c].to_string(),
            points: trajectory(c)
                .into_iter()
                .map(|(t, x, y, z)| {
                    let (rx, ry, rz) = reference(t);
                    (t, (x - rx).abs() + (y - ry).abs() + (z - rz).abs())
                })
                .collect(),
        })
        .collect()
}

fn panel_series() -> Vec<(String, Vec<Series>)> {
    let names = ["x (m)", "y (m)", "z (m)", "ψ (rad)"];
    names
        .iter()
        .enumerate()
        .map(|(axis, name)| {
            let series = (0..CONTROLLERS.len())
                .map(|c| Series {
                    label: CONTROLLERS[c].to_string(),
                    points: trajectory(c)
                        .into_iter()
                        .map(|(t, x, y, z)| {
                            let psi = 0.02 * (c as f64 + 1.0) * (0.5 * t).sin();
                            (t, [x, y, z, psi][axis])
                        })
                        .collect(),
                })
                .collect();
            (name.to_string(), series)
        })
        .collect()
}

fn trajectory_series() -> Vec<Series3> {
    (0..CONTROLLERS.len())
        .map(|c| Series3 {
            label: CONTROLLERS[c].to_string(),
            points: trajectory(c)
                .into_iter()
                .map(|(_, x, y, z)| (x, y, z))
                .collect(),
        })
        .collect()
}

fn box_groups() -> Vec<(String, Vec<f64>)> {
    vec![
        (
            "RLQR".to_string(),
            vec![0.0616, 0.0631, 0.0598, 0.0642, 0.0605],
        ),
        (
            "RLQR + Arch 2".to_string(),
            vec![0.0402, 0.0421, 0.0395, 0.0450, 0.0388],
        ),
        (
            "LQR".to_string(),
            vec![0.0812, 0.0790, 0.0855, 0.0801, 0.0830],
        ),
        (
            "LQR + Arch 2".to_string(),
            vec![0.0511, 0.0530, 0.0497, 0.0562, 0.0505],
        ),
    ]
}

fn bar_data() -> (Vec<String>, Vec<(String, Vec<f64>)>) {
    (
        vec![
            "RLQR + Arch 2".to_string(),
            "LQR + Arch 2".to_string(),
            "PID + Arch 2".to_string(),
        ],
        vec![
            ("controller".to_string(), vec![63.81, 58.40, 71.24]),
            (
                "DNN compensation (ν)".to_string(),
                vec![36.19, 41.60, 28.76],
            ),
        ],
    )
}

/// Draws every kind of figure into `dir`; returns (PNG, SVG, expected size, texts the SVG must hold) per figure.
/// (PNG, SVG, PNG size, texts the SVG must contain) per figure.
type Drawn = (PathBuf, PathBuf, (u32, u32), Vec<String>);

fn draw_all(dir: &OutDir) -> Vec<Drawn> {
    let mut out = Vec::new();
    let mut push = |paths: [PathBuf; 2], size, texts: &[&str]| {
        let [png, svg] = paths;
        out.push((
            png,
            svg,
            size,
            texts.iter().map(|t| t.to_string()).collect(),
        ));
    };

    let mut texts = vec![
        "ℓ1 tracking error, gusts + turbulence",
        "t (s)",
        "ℓ1 error (m)",
    ];
    texts.extend(CONTROLLERS);
    let paths = figures::lines(
        &dir.stem("fig10_error"),
        "ℓ1 tracking error, gusts + turbulence",
        "t (s)",
        "ℓ1 error (m)",
        &error_series(),
    )
    .unwrap();
    push(paths, (1280, 800), &texts);

    let mut texts = vec![
        "Position and heading vs time",
        "t (s)",
        "x (m)",
        "y (m)",
        "z (m)",
        "ψ (rad)",
    ];
    texts.extend(CONTROLLERS);
    let paths = figures::panels(
        &dir.stem("fig9_states"),
        "Position and heading vs time",
        "t (s)",
        &panel_series(),
    )
    .unwrap();
    push(paths, (1280, 1100), &texts);

    let mut texts = vec!["Trajectories (µ = 0.5)", "x (m)", "y (m)", "z (m)"];
    texts.extend(CONTROLLERS);
    let paths = figures::trajectory3d(
        &dir.stem("fig8_trajectory"),
        "Trajectories (µ = 0.5)",
        &trajectory_series(),
    )
    .unwrap();
    push(paths, (1280, 800), &texts);

    let groups = box_groups();
    let mut texts = vec!["MAE per run, 5 seeds", "MAE (m)"];
    texts.extend(groups.iter().map(|(g, _)| g.as_str()));
    let paths = figures::boxplot(
        &dir.stem("fig18_mae"),
        "MAE per run, 5 seeds",
        "MAE (m)",
        &groups,
    )
    .unwrap();
    push(paths, (1280, 800), &texts);

    let (categories, parts) = bar_data();
    let mut texts = vec![
        "Control composition",
        "share of |u| (%)",
        "63.8 %",
        "36.2 %",
        "71.2 %",
    ];
    texts.extend(categories.iter().map(|c| c.as_str()));
    texts.extend(parts.iter().map(|(p, _)| p.as_str()));
    let paths = figures::stacked_bars(
        &dir.stem("fig17_composition"),
        "Control composition",
        "share of |u| (%)",
        &categories,
        &parts,
    )
    .unwrap();
    push(paths, (1280, 800), &texts);
    out
}

/// Width and height from the IHDR chunk, after checking the signature.
fn png_size(png: &Path) -> (u32, u32) {
    let bytes = std::fs::read(png).unwrap();
    assert!(bytes.len() > 24, "{}: too short for a PNG", png.display());
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: no PNG signature",
        png.display()
    );
    assert_eq!(
        &bytes[12..16],
        b"IHDR",
        "{}: first chunk is not IHDR",
        png.display()
    );
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

/// Text as plotters writes it inside an SVG `<text>` element.
fn svg_escaped(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// The contents of every `<text>` element, trimmed (plotters writes each on a line of its own; SVG collapses the
/// white space around it).
fn svg_texts(body: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = body;
    while let Some(start) = rest.find("<text") {
        rest = &rest[start..];
        let open_end = rest.find('>').expect("unterminated <text");
        let close = rest.find("</text>").expect("<text> without </text>");
        out.push(rest[open_end + 1..close].trim().to_string());
        rest = &rest[close..];
    }
    out
}

fn svg_body(svg: &Path) -> String {
    let text = std::fs::read_to_string(svg).unwrap();
    let body = match text.strip_prefix("<?xml") {
        Some(rest) => rest[rest.find("?>").expect("unterminated <?xml") + 2..]
            .trim_start()
            .to_string(),
        None => text.trim_start().to_string(),
    };
    assert!(
        body.starts_with("<svg"),
        "{}: does not start with <svg",
        svg.display()
    );
    assert!(
        body.trim_end().ends_with("</svg>"),
        "{}: does not end with </svg>",
        svg.display()
    );
    assert!(
        !body.contains("href") && !body.contains("url("),
        "{}: references an external file",
        svg.display()
    );
    body
}

#[test]
fn every_figure_writes_a_png_of_the_right_size_and_an_svg_with_its_texts() {
    let dir = OutDir::new("every_figure");
    for (png, svg, size, texts) in draw_all(&dir) {
        assert_eq!(png_size(&png), size, "{}", png.display());
        let png_bytes = std::fs::metadata(&png).unwrap().len();
        assert!(
            png_bytes > 10_000,
            "{}: only {png_bytes} bytes, blank?",
            png.display()
        );
        let found = svg_texts(&svg_body(&svg));
        for text in texts {
            assert!(
                found.contains(&svg_escaped(&text)),
                "{}: no text {text:?} in {found:?}",
                svg.display()
            );
        }
    }
}

#[test]
fn the_same_call_twice_gives_the_same_bytes() {
    let dir = OutDir::new("deterministic");
    let first: Vec<(Vec<u8>, Vec<u8>)> = draw_all(&dir)
        .into_iter()
        .map(|(png, svg, _, _)| (std::fs::read(png).unwrap(), std::fs::read(svg).unwrap()))
        .collect();
    let second = draw_all(&dir);
    assert_eq!(first.len(), second.len());
    for ((png_bytes, svg_bytes), (png, svg, _, _)) in first.iter().zip(&second) {
        assert!(
            *png_bytes == std::fs::read(png).unwrap(),
            "{} changed",
            png.display()
        );
        assert!(
            *svg_bytes == std::fs::read(svg).unwrap(),
            "{} changed",
            svg.display()
        );
    }
}

#[test]
fn bad_data_still_draws_both_files() {
    let dir = OutDir::new("bad_data");
    let check = |paths: Result<[PathBuf; 2], String>, size: (u32, u32)| {
        let [png, svg] = paths.unwrap();
        assert_eq!(png_size(&png), size, "{}", png.display());
        svg_body(&svg);
    };
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let empty = Series {
        label: "empty".into(),
        points: vec![],
    };
    let nans = Series {
        label: "NaN".into(),
        points: vec![(nan, 1.0), (1.0, nan), (inf, -inf)],
    };
    let single = Series {
        label: "one point".into(),
        points: vec![(2.0, 3.0)],
    };
    let flat = Series {
        label: "flat".into(),
        points: vec![(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)],
    };
    let vertical = Series {
        label: "same x".into(),
        points: vec![(5.0, 1.0), (5.0, 2.0)],
    };
    let huge = Series {
        label: "huge".into(),
        points: vec![(0.0, -1e300), (1.0, 1e300), (2.0, 1e308), (3.0, 0.5)],
    };
    let gappy = Series {
        label: "gap".into(),
        points: vec![(0.0, 1.0), (1.0, nan), (2.0, 2.0), (3.0, 2.5)],
    };

    for (name, series) in [
        ("none", vec![]),
        ("empty", vec![empty.clone()]),
        ("nan", vec![nans.clone()]),
        ("single", vec![single.clone()]),
        ("flat", vec![flat.clone()]),
        ("vertical", vec![vertical.clone()]),
        ("huge", vec![huge.clone()]),
        (
            "mixed",
            vec![empty.clone(), nans.clone(), single.clone(), gappy.clone()],
        ),
    ] {
        check(
            figures::lines(
                &dir.stem(&format!("lines_{name}")),
                "bad",
                "t (s)",
                "e (m)",
                &series,
            ),
            (1280, 800),
        );
        let panels = [
            ("a".to_string(), series.clone()),
            ("b".to_string(), vec![flat.clone()]),
        ];
        check(
            figures::panels(
                &dir.stem(&format!("panels_{name}")),
                "bad",
                "t (s)",
                &panels,
            ),
            (1280, 1100),
        );
    }
    check(
        figures::panels(&dir.stem("panels_none_at_all"), "bad", "t (s)", &[]),
        (1280, 1100),
    );

    let s3 = |label: &str, points: Vec<(f64, f64, f64)>| Series3 {
        label: label.into(),
        points,
    };
    for (name, series) in [
        ("none", vec![]),
        ("empty", vec![s3("empty", vec![])]),
        (
            "nan",
            vec![s3("NaN", vec![(nan, 0.0, 0.0), (0.0, inf, 0.0)])],
        ),
        ("single", vec![s3("one", vec![(1.0, 1.0, 1.0)])]),
        (
            "flat",
            vec![s3(
                "flat",
                vec![(0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (2.0, 0.0, 1.0)],
            )],
        ),
    ] {
        check(
            figures::trajectory3d(&dir.stem(&format!("traj_{name}")), "bad", &series),
            (1280, 800),
        );
    }

    for (name, groups) in [
        ("none", vec![]),
        ("empty", vec![("empty".to_string(), vec![])]),
        ("nan", vec![("NaN".to_string(), vec![nan, inf])]),
        (
            "single",
            vec![
                ("one".to_string(), vec![0.05]),
                ("equal".to_string(), vec![0.1, 0.1, 0.1]),
            ],
        ),
    ] {
        check(
            figures::boxplot(&dir.stem(&format!("box_{name}")), "bad", "MAE (m)", &groups),
            (1280, 800),
        );
    }

    let cats = vec!["a".to_string(), "b".to_string()];
    for (name, categories, parts) in [
        ("none", vec![], vec![]),
        ("no_parts", cats.clone(), vec![]),
        (
            "nan",
            cats.clone(),
            vec![("p".to_string(), vec![nan, -5.0])],
        ),
        (
            "short",
            cats.clone(),
            vec![
                ("p".to_string(), vec![50.0]),
                ("q".to_string(), vec![0.5, 100.0, 7.0]),
            ],
        ),
    ] {
        check(
            figures::stacked_bars(
                &dir.stem(&format!("bars_{name}")),
                "bad",
                "%",
                &categories,
                &parts,
            ),
            (1280, 800),
        );
    }
}

#[test]
fn an_unwritable_path_is_an_error_naming_it() {
    let stem = Path::new("/proc/nonexistent/x");
    let (categories, parts) = bar_data();
    let results = [
        figures::lines(stem, "t", "x", "y", &error_series()),
        figures::panels(stem, "t", "x", &panel_series()),
        figures::trajectory3d(stem, "t", &trajectory_series()),
        figures::boxplot(stem, "t", "y", &box_groups()),
        figures::stacked_bars(stem, "t", "y", &categories, &parts),
    ];
    for result in results {
        let err = result.expect_err("writing under /proc/nonexistent must fail");
        assert!(err.starts_with("cannot draw /proc/nonexistent/x."), "{err}");
    }
}

#[test]
fn a_stem_with_a_dot_keeps_it() {
    let dir = OutDir::new("dotted");
    let [png, svg] = figures::lines(&dir.stem("fig.10"), "t", "x", "y", &error_series()).unwrap();
    assert_eq!(png, dir.stem("fig.10.png"));
    assert_eq!(svg, dir.stem("fig.10.svg"));
    assert!(png.exists() && svg.exists());
}

/// The points of every `<polyline>` of an SVG with at least `min` points, in pixels.
fn polylines(svg: &str, min: usize) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|p| {
            let pts = p.split("points=\"").nth(1)?.split('"').next()?;
            let v: Vec<(f64, f64)> = pts
                .split_whitespace()
                .filter_map(|xy| {
                    let (x, y) = xy.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            (v.len() >= min).then_some(v)
        })
        .collect()
}

/// Data is drawn where it must be: two straight lines y = x and y = 10 − x over x ∈ [0, 10] come out as two
/// polylines of 11 points each, on straight lines in pixels, one rising and one falling (SVG y grows downwards),
/// crossing at the same pixel column (x = 5), over the same horizontal span.
#[test]
fn lines_are_drawn_at_their_data_coordinates() {
    let out = OutDir::new("coordinates");
    let up = Series {
        label: "up".into(),
        points: (0..=10).map(|i| (i as f64, i as f64)).collect(),
    };
    let down = Series {
        label: "down".into(),
        points: (0..=10).map(|i| (i as f64, 10.0 - i as f64)).collect(),
    };
    let [_, svg] = figures::lines(&out.stem("xy"), "two lines", "x", "y", &[up, down]).unwrap();
    let text = std::fs::read_to_string(svg).unwrap();
    let lines = polylines(&text, 11);
    assert_eq!(lines.len(), 2, "two data polylines: {lines:?}");
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l.len(), 11, "series {k}: one vertex per point");
        let (x0, y0) = l[0];
        let (x1, y1) = l[10];
        assert!(x1 > x0 + 100.0, "series {k} spans the plot: {l:?}");
        let slope = (y1 - y0) / (x1 - x0);
        for &(x, y) in l {
            let expect = y0 + slope * (x - x0);
            assert!(
                (y - expect).abs() < 1.5,
                "series {k} not straight at ({x}, {y}): {l:?}"
            );
        }
        // Equal spacing in x: the data's x are equally spaced.
        for w in l.windows(2) {
            assert!(((w[1].0 - w[0].0) - (x1 - x0) / 10.0).abs() < 1.5, "{l:?}");
        }
    }
    let (a, b) = (&lines[0], &lines[1]);
    assert!(a[10].1 < a[0].1, "y = x rises (pixel y falls): {a:?}");
    assert!(b[10].1 > b[0].1, "y = 10 − x falls: {b:?}");
    assert!(
        (a[0].0 - b[0].0).abs() < 1.5 && (a[10].0 - b[10].0).abs() < 1.5,
        "same x span"
    );
    // They cross at x = 5 (vertex 5 of both): same pixel there, and the ends mirror each other.
    assert!(
        (a[5].0 - b[5].0).abs() < 1.5 && (a[5].1 - b[5].1).abs() < 1.5,
        "{a:?} {b:?}"
    );
    assert!((a[0].1 - b[10].1).abs() < 1.5 && (a[10].1 - b[0].1).abs() < 1.5);
}

#[test]
fn a_symlink_planted_where_a_figure_goes_is_replaced_and_its_target_kept() {
    // The output folder holds links named like the figure's two files, pointing at files outside it: drawing
    // replaces the links with regular files (as a run does with log.csv) and leaves the targets alone.
    let dir = OutDir::new("planted");
    let outside = OutDir::new("planted-outside");
    let mut targets = vec![];
    for ext in ["png", "svg"] {
        let target = outside.stem(&format!("precious.{ext}"));
        std::fs::write(&target, "keep me").unwrap();
        std::os::unix::fs::symlink(&target, dir.stem(&format!("fig.{ext}"))).unwrap();
        targets.push(target);
    }
    let [png, svg] = figures::lines(&dir.stem("fig"), "t", "x", "y", &error_series()).unwrap();
    for target in &targets {
        assert_eq!(
            std::fs::read(target).unwrap(),
            b"keep me",
            "{} was written through a planted link",
            target.display()
        );
    }
    for p in [&png, &svg] {
        let meta = std::fs::symlink_metadata(p).unwrap();
        assert!(meta.is_file(), "{} is still a link", p.display());
    }
    assert_eq!(png_size(&png), (1280, 800));
    svg_body(&svg);
    // Nothing else is left in the folder (no staging directory).
    let mut names: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["fig.png", "fig.svg"]);
}
