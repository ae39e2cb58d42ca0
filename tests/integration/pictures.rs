//! The pictures as a reader sees them: each kind rendered by headless Chromium to PNG and
//! checked on the pixels that matter (heatmaps without seams and with the exact cell colours,
//! agents' colours where the agents are, the animation changing between two times), plus the
//! sizes the issue asks for. With PLANNER_UPDATE_DOCS=1 the screenshots are copied to docs/.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::common::root;

fn planner() -> Command {
    Command::new(env!("CARGO_BIN_EXE_planner"))
}

fn run(args: &[&str]) {
    let r = planner().args(args).output().unwrap();
    assert!(r.status.success(), "planner {args:?}: {}", String::from_utf8_lossy(&r.stderr));
}

/// A decoded RGB screenshot.
pub struct Shot {
    pub w: usize,
    pub h: usize,
    pub rgb: Vec<u8>,
}

impl Shot {
    pub fn px(&self, x: usize, y: usize) -> [u8; 3] {
        let k = (y.min(self.h - 1) * self.w + x.min(self.w - 1)) * 3;
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }
}

/// Decodes a PNG (any 8-bit colour type) to RGB.
pub fn decode(path: &Path) -> Shot {
    let mut dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for p in buf[..w * h * ch].chunks(ch) {
        match ch {
            1 | 2 => rgb.extend_from_slice(&[p[0], p[0], p[0]]),
            _ => rgb.extend_from_slice(&p[..3]),
        }
    }
    Shot { w, h, rgb }
}

/// The `width` and `height` of an SVG's root element [px].
fn svg_size(svg: &str) -> (u32, u32) {
    let doc = roxmltree::Document::parse(svg).unwrap();
    let r = doc.root_element();
    let n = |a: &str| r.attribute(a).unwrap().trim_end_matches("px").parse::<f64>().unwrap().ceil() as u32;
    (n("width"), n("height"))
}

/// Screenshots `page` (an SVG or HTML file) at `size` with headless Chromium.
fn chromium(page: &Path, size: (u32, u32), out: &Path) -> Shot {
    let _ = std::fs::remove_file(out);
    let r = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--allow-file-access-from-files",
            &format!("--screenshot={}", out.display()),
            &format!("--window-size={},{}", size.0, size.1),
        ])
        .arg(page)
        .output()
        .expect("chromium is installed (Debian package `chromium`; .ci/run installs it)");
    assert!(out.exists(), "chromium wrote no screenshot: {}", String::from_utf8_lossy(&r.stderr));
    decode(out)
}

/// Renders an SVG file as it is.
fn shoot(svg: &Path, out: &Path) -> Shot {
    let text = std::fs::read_to_string(svg).unwrap();
    chromium(svg, svg_size(&text), out)
}

/// Renders an animated SVG paused at `t` seconds: a wrapper page (the page, not the picture,
/// has the script) inlines the SVG and seeks its timeline.
fn shoot_at(svg: &Path, t: f64, out: &Path) -> Shot {
    let text = std::fs::read_to_string(svg).unwrap();
    let size = svg_size(&text);
    let page = out.with_extension("html");
    let html = format!(
        "<!DOCTYPE html><html><body style=\"margin:0;background:#000\">{text}<script>const s=document.querySelector('svg');s.pauseAnimations();s.setCurrentTime({t});</script></body></html>"
    );
    std::fs::write(&page, html).unwrap();
    chromium(&page, size, out)
}

/// An embedded raster of a picture: its class, the world rectangle and the pixel rectangle.
#[derive(Debug, Clone)]
struct Layer {
    class: String,
    world: [f64; 4],
    px: [f64; 4],
    /// The part of `px` shown (a raster reaching past the plotting area is clipped to it).
    shown: [f64; 4],
    png: Vec<u8>,
}

impl Layer {
    /// The screenshot pixel of world point (x, y).
    fn to_px(&self, x: f64, y: f64) -> (usize, usize) {
        let [wx0, wy0, wx1, wy1] = self.world;
        let [px0, py0, px1, py1] = self.px;
        let u = px0 + (x - wx0) / (wx1 - wx0) * (px1 - px0);
        let v = py0 + (wy1 - y) / (wy1 - wy0) * (py1 - py0);
        (u.max(0.0) as usize, v.max(0.0) as usize)
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| *c != b'=').collect();
    let mut out = Vec::new();
    for c in bytes.chunks(4) {
        let n = c.iter().enumerate().fold(0u32, |n, (i, &b)| n | (val(b) as u32) << (18 - 6 * i));
        for k in 0..c.len() - 1 {
            out.push((n >> (16 - 8 * k)) as u8);
        }
    }
    out
}

/// The rasters carrying `data-world` / `data-px` (the picture's field and road layers).
fn layers(svg: &str) -> Vec<Layer> {
    let doc = roxmltree::Document::parse(svg).unwrap();
    let nums = |s: &str| -> [f64; 4] {
        let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
        [v[0], v[1], v[2], v[3]]
    };
    doc.descendants()
        .filter(|n| n.attribute("data-world").is_some())
        .map(|n| {
            let img =
                if n.has_tag_name("image") { n } else { n.descendants().find(|d| d.has_tag_name("image")).unwrap() };
            let href = img.attribute("href").unwrap();
            let px = nums(n.attribute("data-px").unwrap());
            let shown = if n.has_tag_name("svg") {
                let a = |k: &str| n.attribute(k).unwrap().parse::<f64>().unwrap();
                [a("x"), a("y"), a("x") + a("width"), a("y") + a("height")]
            } else {
                px
            };
            Layer {
                class: img.attribute("class").unwrap_or("").to_string(),
                world: nums(n.attribute("data-world").unwrap()),
                px,
                shown,
                png: base64_decode(href.trim_start_matches("data:image/png;base64,")),
            }
        })
        .collect()
}

/// Rows of `shot` inside `rect` brighter than both neighbours on most of the width: seams.
fn seam_rows(shot: &Shot, rect: [f64; 4]) -> Vec<usize> {
    let (x0, x1) = (rect[0].max(0.0) as usize + 1, (rect[2] as usize).min(shot.w) - 1);
    let (y0, y1) = (rect[1].max(0.0) as usize + 1, (rect[3] as usize).min(shot.h) - 1);
    let lum = |p: [u8; 3]| p[0] as i32 + p[1] as i32 + p[2] as i32;
    (y0 + 1..y1 - 1)
        .filter(|&y| {
            let brighter = (x0..x1)
                .filter(|&x| {
                    let (a, b, c) = (lum(shot.px(x, y - 1)), lum(shot.px(x, y)), lum(shot.px(x, y + 1)));
                    b > a + 12 && b > c + 12
                })
                .count();
            brighter * 2 > x1 - x0
        })
        .collect()
}

/// Checks the raster layers of `svg` alone in the browser: no seam rows and the exact colours
/// of the cells (road, heat composited over it by alpha).
fn check_layers(svg_path: &Path, dir: &Path, name: &str) {
    let svg = std::fs::read_to_string(svg_path).unwrap();
    let ls = layers(&svg);
    assert!(!ls.is_empty(), "{name}: raster layers");
    let (w, h) = svg_size(&svg);
    // Only the rasters, at their places: what the browser makes of them, without overlays.
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let mut only = format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}">"#);
    for n in doc.descendants().filter(|n| n.attribute("data-world").is_some()) {
        only.push_str(&svg[n.range()]);
    }
    only.push_str("</svg>");
    let page = dir.join(format!("{name}-layers.svg"));
    std::fs::write(&page, only).unwrap();
    let shot = chromium(&page, (w, h), &dir.join(format!("{name}-layers.png")));
    let road = ls.iter().find(|l| l.class == "road-layer").expect("a road layer");
    assert_eq!(seam_rows(&shot, road.shown), Vec::<usize>::new(), "{name}: no seam rows");
    let decode_png = |bytes: &[u8]| {
        let mut r = png::Decoder::new(std::io::Cursor::new(bytes.to_vec())).read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        (info.width as usize, info.height as usize, buf)
    };
    let (rw, rh, rbuf) = decode_png(&road.png);
    let heat = ls.iter().find(|l| l.class == "heat-layer").map(|l| decode_png(&l.png));
    let [px0, py0, px1, py1] = road.px;
    let mut checked = 0;
    for cy in (0..rh).step_by((rh / 7).max(1)) {
        for cx in (0..rw).step_by((rw / 9).max(1)) {
            let x = px0 + (cx as f64 + 0.5) / rw as f64 * (px1 - px0);
            let y = py0 + (cy as f64 + 0.5) / rh as f64 * (py1 - py0);
            let [sx0, sy0, sx1, sy1] = road.shown;
            if x < sx0 || y < sy0 || x >= sx1 || y >= sy1 || x as usize >= shot.w || y as usize >= shot.h {
                continue;
            }
            let k = (cy * rw + cx) * 4;
            let mut want = [rbuf[k] as f64, rbuf[k + 1] as f64, rbuf[k + 2] as f64];
            if let Some((hw, _, hbuf)) = &heat {
                let a = hbuf[(cy * hw + cx) * 4 + 3] as f64 / 255.0;
                for c in 0..3 {
                    want[c] = want[c] * (1.0 - a) + hbuf[(cy * hw + cx) * 4 + c] as f64 * a;
                }
            }
            let got = shot.px(x as usize, y as usize);
            for c in 0..3 {
                assert!(
                    (got[c] as f64 - want[c]).abs() <= 3.0,
                    "{name}: cell ({cx}, {cy}) is {got:?}, expected {want:?}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 20, "{name}: checked {checked} cells");
}

fn near(p: [u8; 3], c: [f64; 3], tol: f64) -> bool {
    (0..3).all(|i| (p[i] as f64 - c[i]).abs() <= tol)
}

/// The colour a car's footprint shows in field and plan pictures: its class colour at 70 %
/// over whatever is below, so every channel at least 70 % of it.
/// Some pixel within 4 px of the centre qualifies (the plan, labels and outlines may cover
/// the centre itself).
fn shows_agent(shot: &Shot, at: (usize, usize), class: [u8; 3]) -> bool {
    (-4i64..=4).flat_map(|dx| (-4i64..=4).map(move |dy| (dx, dy))).any(|(dx, dy)| {
        let p = shot.px((at.0 as i64 + dx).max(0) as usize, (at.1 as i64 + dy).max(0) as usize);
        (0..3).all(|i| p[i] as f64 >= 0.7 * class[i] as f64 - 4.0)
    })
}

/// Pixels of `shot` within `r` px of `at` matching `pred`.
fn count_near(shot: &Shot, at: (usize, usize), r: usize, pred: impl Fn([u8; 3]) -> bool) -> usize {
    let (x0, y0) = (at.0.saturating_sub(r), at.1.saturating_sub(r));
    (y0..(at.1 + r).min(shot.h))
        .flat_map(|y| (x0..(at.0 + r).min(shot.w)).map(move |x| (x, y)))
        .filter(|&(x, y)| pred(shot.px(x, y)))
        .count()
}

/// The flag box's red (plotters' RED), which neither the heat colours nor the agents use.
fn flag_red(p: [u8; 3]) -> bool {
    p[0] > 200 && p[1] < 60 && p[2] < 60
}

/// risk.svg: a seamless exact heatmap; at the snapshot frame (the riskiest, as `planner risk`
/// picks it from risk.json) the agents in their colours at their places, the ego green at its
/// place (its centre from the same closed loop's steps.csv), the flagged actors boxed in red and
/// no others; the riskiest actors' lines in their colours in the score panel. Returns the screenshot.
fn check_risk(case: &str, dir: &Path, scenario: &planner::scene::Scenario, steps_csv: &str) -> PathBuf {
    let name = format!("{case}-risk");
    let svg_path = dir.join("risk/risk.svg");
    check_layers(&svg_path, dir, &name);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let png = dir.join(format!("{name}.png"));
    let shot = shoot(&svg_path, &png);
    let ls = layers(&svg);
    let road = ls.iter().find(|l| l.class == "road-layer").unwrap().clone();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("risk/risk.json")).unwrap()).unwrap();
    let frames = json["frames"].as_array().unwrap();
    let peak = |f: &serde_json::Value| {
        f["actors"].as_array().unwrap().iter().filter_map(|a| a["score"].as_f64()).fold(0.0, f64::max)
    };
    let k = (0..frames.len()).max_by(|&x, &y| peak(&frames[x]).total_cmp(&peak(&frames[y])).then(y.cmp(&x))).unwrap();
    let t = frames[k]["t"].as_f64().unwrap();
    assert!(svg.contains(&format!("risk at t = {t:.1} s")), "{name}: the snapshot is the riskiest frame, {t} s");
    let [wx0, wy0, wx1, wy1] = road.world;
    let in_view = |p: planner::geometry::Vec2| p.x > wx0 + 3.0 && p.x < wx1 - 3.0 && p.y > wy0 + 3.0 && p.y < wy1 - 3.0;
    let px_per_m = (road.px[2] - road.px[0]) / (wx1 - wx0);
    let (mut seen, mut flagged) = (0, 0);
    for (i, a) in scenario.agents.iter().enumerate() {
        let Some(st) = a.track.state_at(t) else { continue };
        if !in_view(st.pos) {
            continue;
        }
        let at = road.to_px(st.pos.x, st.pos.y);
        let c = planner::plot::class_color(a.class);
        assert!(shows_agent(&shot, at, [c.0, c.1, c.2]), "{name}: agent {} shows its colour at its place", a.id);
        seen += 1;
        // The box is 0.5 m outside the footprint: look within the footprint's half diagonal + 1 m.
        let r = ((a.length.hypot(a.width) / 2.0 + 1.0) * px_per_m).ceil() as usize;
        let red = count_near(&shot, at, r, flag_red);
        let actor = &frames[k]["actors"][i];
        assert_eq!(actor["id"], a.id.as_str());
        if actor["flagged"].as_bool().unwrap() {
            assert!(red >= 20, "{name}: flagged {} is boxed in red ({red} red pixels)", a.id);
            flagged += 1;
        } else {
            // Unless a flagged neighbour's box is in the way.
            let crowded = scenario.agents.iter().enumerate().any(|(j, b)| {
                j != i
                    && frames[k]["actors"][j]["flagged"].as_bool().unwrap()
                    && b.track.state_at(t).is_some_and(|s| (s.pos - st.pos).norm() < a.length + b.length + 2.0)
            });
            assert!(crowded || red == 0, "{name}: {} is not flagged, yet {red} red pixels around it", a.id);
        }
    }
    assert!(seen >= 1, "{name}: agents in view");
    eprintln!("{name}: {seen} agents in view at {t} s, {flagged} flagged");
    let row = steps_csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)).collect::<Vec<f64>>())
        .find(|r| (r[0] - t).abs() < 1e-6)
        .expect("the snapshot's step in steps.csv");
    let (ex, ey) = road.to_px(row[3], row[4]);
    assert!(
        count_near(&shot, (ex, ey), 2, |p| p[1] > 190 && p[0] < 80) >= 3,
        "{name}: the ego is green at its place, found {:?}",
        shot.px(ex, ey)
    );
    // The score panel: outside every raster, each scored actor's line colour (the coloured
    // ones; past those, one grey for all).
    let rects: Vec<[f64; 4]> = ls.iter().map(|l| l.px).collect();
    let outside = |x: usize, y: usize| {
        rects.iter().all(|r| {
            (x as f64) < r[0] - 2.0 || (x as f64) > r[2] + 2.0 || (y as f64) < r[1] - 2.0 || (y as f64) > r[3] + 2.0
        })
    };
    let mut scored: Vec<(usize, f64)> = (0..scenario.agents.len())
        .map(|i| (i, frames.iter().filter_map(|f| f["actors"][i]["score"].as_f64()).fold(0.0, f64::max)))
        .filter(|(_, p)| *p > 0.0)
        .collect();
    scored.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    assert!(!scored.is_empty(), "{name}: scored actors");
    // The lines that rise clear of the others near zero (peaks of at least 10 % of the largest).
    let visible = scored.iter().filter(|s| s.1 >= 0.1 * scored[0].1);
    for (&(i, _), c) in visible.zip(planner::plot::SERIES) {
        let want = [c.0 as f64, c.1 as f64, c.2 as f64];
        let n = (0..shot.h)
            .flat_map(|y| (0..shot.w).map(move |x| (x, y)))
            .filter(|&(x, y)| outside(x, y) && near(shot.px(x, y), want, 24.0))
            .count();
        assert!(n >= 60, "{name}: the score line of {} ({n} pixels of its colour)", scenario.agents[i].id);
    }
    png
}

/// Writes a screenshot for the docs: 5 bits per channel (invisible on these pictures), which
/// halves the PNG.
fn save_small(shot: &Shot, path: &Path) {
    let rgb: Vec<u8> = shot.rgb.iter().map(|v| (v & 0xf8) | (v >> 5)).collect();
    let mut enc =
        png::Encoder::new(std::io::BufWriter::new(std::fs::File::create(path).unwrap()), shot.w as u32, shot.h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::High);
    enc.write_header().unwrap().write_image_data(&rgb).unwrap();
}

struct Case {
    name: &'static str,
    scenario: PathBuf,
}

fn cases() -> Vec<Case> {
    vec![
        Case { name: "cut_in", scenario: root().join("scenarios/cut_in.toml") },
        Case { name: "intersection_left_turn", scenario: root().join("scenarios/intersection_left_turn.toml") },
        Case { name: "us101", scenario: root().join("../shared/data/commonroad/USA_US101-3_3_T-1.xml") },
    ]
}

fn load(path: &Path) -> planner::scene::Scenario {
    planner::io::scenario::load_with(path, &planner::Config::default().commonroad).unwrap().0
}

#[test]
fn every_picture_renders_in_a_browser_as_intended() {
    let base = root().join("target/pictures");
    let update_docs = std::env::var_os("PLANNER_UPDATE_DOCS").is_some();
    for case in cases() {
        let dir = base.join(case.name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let s = case.scenario.to_str().unwrap();
        let d = |sub: &str| dir.join(sub).display().to_string();
        run(&["field", "--scenario", s, "--out", &d("field")]);
        run(&["plan", "--scenario", s, "--out", &d("plan")]);
        run(&["replay", "--scenario", s, "--out", &d("replay")]);
        run(&["risk", "--scenario", s, "--out", &d("risk")]);
        let scenario = load(&case.scenario);
        let mut shots = Vec::new();

        // field.svg and plan.svg: seamless exact heatmaps; agents and ego where they are.
        for (kind, svg) in [("field", dir.join("field/field.svg")), ("plan", dir.join("plan/plan.svg"))] {
            let name = format!("{}-{kind}", case.name);
            check_layers(&svg, &dir, &name);
            let png = dir.join(format!("{name}.png"));
            let shot = shoot(&svg, &png);
            let road = layers(&std::fs::read_to_string(&svg).unwrap()).into_iter().next().unwrap();
            let mut seen = 0;
            for a in &scenario.agents {
                let Some(st) = a.track.state_at(0.0) else { continue };
                let [wx0, wy0, wx1, wy1] = road.world;
                if st.pos.x < wx0 + 3.0 || st.pos.x > wx1 - 3.0 || st.pos.y < wy0 + 3.0 || st.pos.y > wy1 - 3.0 {
                    continue;
                }
                let c = planner::plot::class_color(a.class);
                assert!(
                    shows_agent(&shot, road.to_px(st.pos.x, st.pos.y), [c.0, c.1, c.2]),
                    "{name}: agent {} shows its colour at its place",
                    a.id
                );
                seen += 1;
            }
            assert!(seen >= 1, "{name}: agents in view");
            let e = scenario.ego.start_centre();
            let p = shot.px(road.to_px(e.x, e.y).0, road.to_px(e.x, e.y).1);
            assert!(p[1] > 190 && p[0] < 80, "{name}: the ego is green at its place, found {p:?}");
            shots.push((kind, png));
        }
        let plan_bytes = std::fs::metadata(dir.join("plan/plan.svg")).unwrap().len();
        let replay_bytes = std::fs::metadata(dir.join("replay/replay.svg")).unwrap().len();
        eprintln!("{}: plan.svg {plan_bytes} bytes, replay.svg {replay_bytes} bytes", case.name);
        if case.name == "intersection_left_turn" {
            assert!(plan_bytes < 200_000, "plan.svg of the intersection is {plan_bytes} bytes");
        }
        if case.name == "cut_in" {
            assert!(replay_bytes < 300_000, "replay.svg of the cut-in is {replay_bytes} bytes");
        }

        let csv = std::fs::read_to_string(dir.join("replay/steps.csv")).unwrap();
        shots.push(("risk", check_risk(case.name, &dir, &scenario, &csv)));

        // replay.svg: the agents at the last sampled time show that time's colour.
        let svg = dir.join("replay/replay.svg");
        check_layers(&svg, &dir, &format!("{}-replay", case.name));
        let png = dir.join(format!("{}-replay.png", case.name));
        let shot = shoot(&svg, &png);
        let road = layers(&std::fs::read_to_string(&svg).unwrap()).into_iter().next().unwrap();
        let times: Vec<f64> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        let dt = times[1] - times[0];
        let t_end = *times.last().unwrap();
        let interval = [0.5, 1.0, 2.0, 3.0, 5.0, 10.0].into_iter().find(|i| t_end / i <= 10.0).unwrap();
        let last = ((t_end / interval + 1e-9).floor() * interval / dt).round() as usize;
        let t_last = times[last];
        let c = planner::plot::replay::time_color(t_last / t_end);
        let want = [c.0 as f64, c.1 as f64, c.2 as f64];
        let [wx0, wy0, wx1, wy1] = road.world;
        let (mut seen, mut shown) = (0, 0);
        for a in &scenario.agents {
            let Some(st) = a.track.state_at(t_last) else { continue };
            if st.pos.x < wx0 + 3.0 || st.pos.x > wx1 - 3.0 || st.pos.y < wy0 + 3.0 || st.pos.y > wy1 - 3.0 {
                continue;
            }
            seen += 1;
            let (x, y) = road.to_px(st.pos.x, st.pos.y);
            // The centre or a pixel next to it (labels and outlines may cover one).
            if [(0i64, 0i64), (2, 0), (-2, 0), (0, 2), (0, -2)]
                .iter()
                .any(|(dx, dy)| near(shot.px((x as i64 + dx) as usize, (y as i64 + dy) as usize), want, 40.0))
            {
                shown += 1;
            }
        }
        assert!(
            seen >= 1 && shown * 4 >= seen * 3,
            "{}: {shown} of {seen} agents in the time colour of {t_last} s",
            case.name
        );
        shots.push(("replay", png));

        // replay-animated.svg: at t = 0 and half-way the frames differ, and the cursor moves.
        let anim = dir.join("replay/replay-animated.svg");
        let text = std::fs::read_to_string(&anim).unwrap();
        assert!(!text.contains("<script"), "the animation has no script");
        let dur = t_end + dt;
        let a0 = shoot_at(&anim, 0.0, &dir.join(format!("{}-animation-0.png", case.name)));
        let a1 = shoot_at(&anim, dur / 2.0, &dir.join(format!("{}-animation-mid.png", case.name)));
        let map = layers(&text).into_iter().find(|l| l.class == "road-layer").unwrap();
        let (y0, y1) = (map.px[1].max(64.0) as usize, (map.px[3] as usize).min(a0.h));
        let changed = (y0..y1)
            .flat_map(|y| (0..a0.w).map(move |x| (x, y)))
            .filter(|&(x, y)| !near(a0.px(x, y), a1.px(x, y).map(|v| v as f64), 10.0))
            .count();
        assert!(changed * 100 > (y1 - y0) * a0.w, "{}: the scene changes ({changed} pixels)", case.name);
        let cursor_x = |s: &Shot| {
            let xs: Vec<usize> = (y1..s.h)
                .flat_map(|y| (0..s.w / 2).map(move |x| (x, y)))
                .filter(|&(x, y)| near(s.px(x, y), [255.0, 48.0, 48.0], 30.0))
                .map(|(x, _)| x)
                .collect();
            assert!(!xs.is_empty(), "{}: a cursor", case.name);
            xs.iter().sum::<usize>() as f64 / xs.len() as f64
        };
        assert!(cursor_x(&a1) > cursor_x(&a0) + 50.0, "{}: the cursor moves", case.name);
        shots.push(("animation", dir.join(format!("{}-animation-mid.png", case.name))));

        if update_docs {
            let docs = root().join("docs/pictures");
            std::fs::create_dir_all(&docs).unwrap();
            for (kind, png) in &shots {
                save_small(&decode(png), &docs.join(format!("{}-{kind}.png", case.name)));
            }
        }
    }
}

#[test]
fn replay_writes_a_foxglove_recording() {
    let dir = root().join("target/pictures/mcap");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("cut_in.mcap");
    let s = root().join("scenarios/cut_in.toml");
    run(&[
        "replay",
        "--scenario",
        s.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        file.to_str().unwrap(),
    ]);
    let bytes = std::fs::read(&file).unwrap();
    let steps = std::fs::read_to_string(dir.join("steps.csv")).unwrap().lines().count() - 1;
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let mut topics: Vec<(String, String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("a schema");
            (c.topic.clone(), s.name.clone(), s.encoding.clone(), c.message_encoding.clone())
        })
        .collect();
    topics.sort();
    let want = |t: &str, s: &str| (t.to_string(), s.to_string(), "jsonschema".to_string(), "json".to_string());
    assert_eq!(
        topics,
        vec![
            want("/agents", "foxglove.SceneUpdate"),
            want("/ego", "foxglove.SceneUpdate"),
            want("/ego/state", "planner.EgoState"),
            want("/field", "foxglove.Grid"),
            want("/map", "foxglove.SceneUpdate"),
            want("/plan", "foxglove.SceneUpdate"),
        ]
    );
    let csv = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    let times: Vec<f64> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    let every = planner::record::field_every(times[1] - times[0]);
    assert_eq!(every, 5, "a field every 0.5 s of the 0.1 s steps");
    let mut field_times = Vec::new();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut grid_ok = false;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        if m.channel.topic == "/field" {
            field_times.push(m.log_time);
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON messages");
        let schema = m.channel.schema.as_ref().unwrap();
        let sv: serde_json::Value = serde_json::from_slice(&schema.data).expect("JSON schemas");
        assert_eq!(sv["title"], schema.name.as_str());
        match m.channel.topic.as_str() {
            "/field" if !grid_ok => {
                let n = base64_decode(v["data"].as_str().unwrap()).len();
                let (stride, cols) = (v["row_stride"].as_u64().unwrap() as usize, v["column_count"].as_u64().unwrap());
                assert_eq!(stride, cols as usize * 8);
                assert_eq!(n % stride, 0);
                assert_eq!(v["fields"][0]["name"], "agents");
                assert_eq!(v["fields"][0]["type"], 7, "float32");
                grid_ok = true;
            }
            "/agents" => {
                assert!(v["entities"].as_array().unwrap().iter().all(|e| e["cubes"].as_array().unwrap().len() == 1))
            }
            "/ego/state" => assert!(v["speed"].is_f64() && v["acceleration"].is_f64() && v["risk"].is_f64()),
            _ => {}
        }
    }
    assert!(grid_ok);
    assert_eq!(counts["/map"], 1);
    for t in ["/agents", "/ego", "/plan", "/ego/state"] {
        assert_eq!(counts[t], steps, "{t}: one message per step");
    }
    // The field every fifth step, from the first.
    let want: Vec<u64> = times.iter().step_by(every).map(|t| (t * 1e9).round() as u64).collect();
    assert_eq!(field_times, want, "/field: at 0, 0.5, 1, ... s");
    eprintln!("cut_in.mcap: {} bytes, {steps} steps, {} fields", bytes.len(), field_times.len());
    assert!(bytes.len() < 3_000_000, "the 8 s cut-in's recording is {} bytes", bytes.len());
    // The same run writes the same bytes.
    let again = dir.join("again.mcap");
    run(&[
        "replay",
        "--scenario",
        s.to_str().unwrap(),
        "--out",
        dir.join("again").to_str().unwrap(),
        "--mcap",
        again.to_str().unwrap(),
    ]);
    assert!(std::fs::read(&again).unwrap() == bytes, "deterministic recording");
}

/// The pixel checks can fail: seams, missing agents and a missing flag box are told apart from
/// clean pictures.
#[test]
fn the_pixel_checks_tell_bad_pictures_from_good_ones() {
    let flat = |c: [u8; 3]| Shot { w: 60, h: 40, rgb: c.repeat(60 * 40) };
    let rect = [0.0, 0.0, 60.0, 40.0];
    assert!(seam_rows(&flat([90, 40, 120]), rect).is_empty());
    let mut seams = flat([90, 40, 120]);
    for y in (5..35).step_by(6) {
        for x in 0..60 {
            seams.rgb[(y * 60 + x) * 3..(y * 60 + x) * 3 + 3].copy_from_slice(&[110, 60, 140]);
        }
    }
    assert_eq!(seam_rows(&seams, rect), vec![5, 11, 17, 23, 29]);
    // The hottest heat colour is not a white car; a white car at 70 % over it is.
    let hot = planner::plot::colormap(1.0);
    assert!(!shows_agent(&flat([hot.0, hot.1, hot.2]), (30, 20), [255, 255, 255]));
    let over = |c: u8| (0.7 * 255.0 + 0.3 * c as f64) as u8;
    assert!(shows_agent(&flat([over(hot.0), over(hot.1), over(hot.2)]), (30, 20), [255, 255, 255]));
    assert_eq!(count_near(&flat([hot.0, hot.1, hot.2]), (30, 20), 10, flag_red), 0);
    assert_eq!(count_near(&flat([255, 0, 0]), (30, 20), 10, flag_red), 400);
}
