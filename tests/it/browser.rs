//! The exported pages in a real browser: headless Chromium (WebGL2 on its software
//! renderer) loads each page, draws one frame at the defaults, and the canvas read back must
//! match `sdfc render`'s picture.
//!
//! Without Chromium these tests print a loud SKIP; with `CI=true` they fail instead.

use std::path::{Path, PathBuf};
use std::process::Command;

use sdfc::render::{render, RenderOptions};

use crate::support::*;

/// The Chromium binary, or `None` (after a loud SKIP) when there is none.
fn chromium() -> Option<PathBuf> {
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        let ok = Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(PathBuf::from(name));
        }
    }
    assert!(
        !std::env::var("CI").is_ok_and(|v| v == "true"),
        "CI=true but Chromium is not on PATH (apt-get install chromium)"
    );
    eprintln!("\n*** SKIP: the browser tests need Chromium (apt-get install chromium); the exported pages were NOT loaded ***\n");
    None
}

/// Loads `page` headless and returns its DOM after the page's script ran.
fn dump_dom(browser: &Path, page: &Path, fragment: &str) -> String {
    let profile = std::env::temp_dir().join(format!(
        "sdfc-chromium-profile-{}-{}",
        std::process::id(),
        page.file_stem().and_then(|s| s.to_str()).unwrap_or("page")
    ));
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--virtual-time-budget=30000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}#{fragment}", page.display()))
        .output()
        .expect("run chromium");
    let _ = std::fs::remove_dir_all(&profile);
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let mut out = Vec::new();
    let (mut acc, mut bits) = (0u32, 0);
    for v in text.bytes().filter_map(value) {
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    out
}

/// The RGB pixels of a PNG data URL.
fn decode_png(url: &str) -> (usize, usize, Vec<u8>) {
    let bytes = base64_decode(url.trim_start_matches("data:image/png;base64,"));
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("a frame");
    let channels = info.color_type.samples();
    let rgb = buf[..info.buffer_size()]
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width as usize, info.height as usize, rgb)
}

fn differing(a: &[u8], b: &[u8], tol: u8) -> usize {
    a.chunks(3)
        .zip(b.chunks(3))
        .filter(|(x, y)| x.iter().zip(y.iter()).any(|(p, q)| p.abs_diff(*q) > tol))
        .count()
}

/// Each page, loaded headless, draws what `sdfc render` draws at the same size.
#[test]
fn exported_pages_render_what_sdfc_render_renders() {
    let Some(browser) = chromium() else { return };
    let dir = std::env::temp_dir().join(format!("sdfc-pages-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (w, h) = (64usize, 48usize);
    let mut failures = Vec::new();
    for name in [
        "sphere.sdf",
        "snowman.sdf",
        "material.sdf",
        "circle.sdf",
        "star.sdf",
    ] {
        let scene = load_file(&examples_dir().join(name)).expect("loads");
        let page = sdfc::codegen::html(&scene, name, &["a fact".to_string()]).expect("exports");
        assert!(
            !page.contains("http://") && !page.contains("https://"),
            "{name}: the page refers to the network"
        );
        let path = dir.join(format!("{}.html", name.trim_end_matches(".sdf")));
        std::fs::write(&path, &page).expect("write page");
        let dom = dump_dom(&browser, &path, &format!("readback={w}x{h}"));
        let Some(url) = dom
            .split("<pre id=\"readback\">")
            .nth(1)
            .and_then(|s| s.split("</pre>").next())
            .filter(|s| s.starts_with("data:image/png"))
        else {
            failures.push(format!("{name}: no picture read back:\n{dom}"));
            continue;
        };
        let (pw, ph, rgb) = decode_png(url);
        assert_eq!((pw, ph), (w, h), "{name}");
        let cpu = render(
            &scene,
            &RenderOptions {
                width: w,
                height: h,
                ..RenderOptions::default()
            },
            None,
        )
        .expect("cpu render");
        let want = cpu.image.rgb();
        let coarse = differing(&rgb, want, 24);
        let fine = differing(&rgb, want, 6);
        eprintln!(
            "{name}: {fine} pixels differ by more than 6/255, {coarse} by more than 24/255, of {}",
            w * h
        );
        let n = (w * h) as f64;
        if coarse as f64 > 0.03 * n || fine as f64 > 0.10 * n {
            failures.push(format!(
                "{name}: {coarse} pixels differ by more than 24/255, {fine} by more than 6/255"
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
