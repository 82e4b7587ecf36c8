//! The shaders in a real browser: headless Chromium (WebGL2 through ANGLE and WebGPU
//! through Dawn, both on its software renderer SwiftShader) loads each exported page, draws
//! one frame at the defaults with each API, and the canvas read back must match
//! `sdfc render`'s picture.
//!
//! The browser is driven over the DevTools protocol on a pipe (`--remote-debugging-pipe`:
//! JSON messages ending in NUL, commands on fd 3, answers on fd 4), so a test can wait for
//! the page's promise instead of for the load event. One browser serves each test.
//!
//! Without Chromium these tests print a loud SKIP; with `CI=true` they fail instead. The
//! same holds for a Chromium whose WebGPU finds no adapter.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::Duration;

use serde_json::{json, Value};

use sdfc::render::{render, RenderOptions};

use crate::support::*;

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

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
        !in_ci(),
        "CI=true but Chromium is not on PATH (apt-get install chromium)"
    );
    skip_loudly("the browser tests need Chromium (apt-get install chromium); no shader was run in a browser");
    None
}

/// How long one command may take: a first frame in SwiftShader can take seconds.
const TIMEOUT: Duration = Duration::from_secs(60);

/// One headless Chromium, driven over the DevTools pipe, with one page (tab) attached.
struct Browser {
    child: Child,
    to: ChildStdin,
    from: Receiver<Value>,
    next: u64,
    session: String,
    profile: PathBuf,
    /// How long one command may take.
    timeout: Duration,
}

impl Browser {
    /// Starts the browser with WebGL2 and WebGPU on SwiftShader.
    fn start(binary: &Path, tag: &str) -> Browser {
        let profile =
            std::env::temp_dir().join(format!("sdfc-chromium-{}-{tag}", std::process::id()));
        let flags = [
            "--headless",
            "--no-sandbox",
            "--no-first-run",
            "--disable-quic",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--enable-unsafe-webgpu",
            "--use-webgpu-adapter=swiftshader",
            // Without Vulkan the GPU process finds no shared-image backing for a WebGPU
            // canvas, and the device is lost at the first draw into it.
            "--enable-features=Vulkan",
            "--use-vulkan=swiftshader",
            "--remote-debugging-pipe",
        ];
        // The shell hands the pipes to the browser as fds 3 (commands) and 4 (answers).
        let script = format!(
            "exec \"$0\" {} --user-data-dir=\"$1\" 3<&0 4>&1 </dev/null >/dev/null 2>/dev/null",
            flags.join(" ")
        );
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(script)
            .arg(binary)
            .arg(&profile)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("start chromium");
        let to = child.stdin.take().expect("stdin");
        let mut reader = BufReader::new(child.stdout.take().expect("stdout"));
        let (tx, from) = mpsc::channel();
        std::thread::spawn(move || loop {
            let mut buf = Vec::new();
            match reader.read_until(0, &mut buf) {
                Ok(0) | Err(_) => return,
                Ok(_) => {
                    buf.pop();
                    if let Ok(v) = serde_json::from_slice::<Value>(&buf) {
                        if tx.send(v).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        let mut b = Browser {
            child,
            to,
            from,
            next: 0,
            session: String::new(),
            profile,
            timeout: TIMEOUT,
        };
        let target = b
            .call("Target.createTarget", json!({ "url": "about:blank" }))
            .expect("a tab");
        let target = target["targetId"].clone();
        let attached = b
            .call(
                "Target.attachToTarget",
                json!({ "targetId": target, "flatten": true }),
            )
            .expect("attach to the tab");
        b.session = attached["sessionId"]
            .as_str()
            .unwrap_or_default()
            .to_string();
        b.call("Page.enable", json!({})).expect("Page.enable");
        b
    }

    /// Sends one command (to the tab once attached) and waits for its answer.
    fn call(&mut self, method: &str, params: Value) -> Result<Value, String> {
        self.next += 1;
        let id = self.next;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if !self.session.is_empty() {
            msg["sessionId"] = json!(self.session);
        }
        let mut bytes = serde_json::to_vec(&msg).map_err(|e| e.to_string())?;
        bytes.push(0);
        self.to
            .write_all(&bytes)
            .and_then(|()| self.to.flush())
            .map_err(|e| format!("{method}: the browser went away: {e}"))?;
        loop {
            let m = self
                .from
                .recv_timeout(self.timeout)
                .map_err(|e| format!("{method}: no answer: {e}"))?;
            if m["id"] == json!(id) {
                return match m.get("error") {
                    Some(e) => Err(format!("{method}: {e}")),
                    None => Ok(m["result"].clone()),
                };
            }
        }
    }

    /// Loads `url` in the tab and waits for its load event.
    fn load(&mut self, url: &str) -> Result<(), String> {
        // From a blank page, so a URL that differs only in its fragment loads anew.
        for u in ["about:blank", url] {
            self.call("Page.navigate", json!({ "url": u }))?;
            loop {
                let m = self
                    .from
                    .recv_timeout(self.timeout)
                    .map_err(|e| format!("loading {u}: {e}"))?;
                if m["method"] == "Page.loadEventFired" {
                    break;
                }
            }
        }
        Ok(())
    }

    /// Evaluates `expression` in the page, waiting for it if it is a promise.
    fn eval(&mut self, expression: &str) -> Result<Value, String> {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expression, "awaitPromise": true, "returnByValue": true }),
        )?;
        if let Some(e) = r.get("exceptionDetails") {
            return Err(format!("the page threw: {e}"));
        }
        Ok(r["result"]["value"].clone())
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        self.timeout = Duration::from_secs(5);
        let _ = self.call("Browser.close", json!({}));
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// Whether WebGPU has an adapter in this browser; a loud SKIP (a failure in CI) when not.
fn webgpu_works(browser: &mut Browser, dir: &Path) -> bool {
    let probe = dir.join("probe.html");
    std::fs::write(&probe, "<!doctype html><title>probe</title>").expect("write probe");
    let answer = browser
        .load(&format!("file://{}", probe.display()))
        .and_then(|()| {
            browser.eval(
                "(async () => { if (!navigator.gpu) return 'navigator.gpu is missing'; \
                 const a = await navigator.gpu.requestAdapter(); \
                 return a ? 'ok' : 'requestAdapter gave null'; })()",
            )
        });
    match answer {
        Ok(v) if v == "ok" => true,
        other => {
            let why = format!(
                "WebGPU does not run in this headless Chromium ({other:?}; flags tried: \
                 --enable-unsafe-webgpu --use-webgpu-adapter=swiftshader \
                 --enable-unsafe-swiftshader); the WebGPU path was NOT tested"
            );
            assert!(!in_ci(), "CI=true: {why}");
            skip_loudly(&why);
            false
        }
    }
}

/// A page's read-back: the API that drew and the picture, or why there is none.
struct Readback {
    api: String,
    rgb: Vec<u8>,
    size: (usize, usize),
    ms: f64,
}

/// Loads `page` with `fragment` and waits for `window.sdfcReadback`.
fn readback(browser: &mut Browser, page: &Path, fragment: &str) -> Result<Readback, String> {
    browser.load(&format!("file://{}#{fragment}", page.display()))?;
    let v = browser.eval("window.sdfcReadback")?;
    let Some(url) = v["png"].as_str() else {
        return Err(format!("no picture read back: {v}"));
    };
    let (w, h, rgb) = decode_png(url);
    Ok(Readback {
        api: v["api"].as_str().unwrap_or_default().to_string(),
        rgb,
        size: (w, h),
        ms: v["ms"].as_f64().unwrap_or(f64::NAN),
    })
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

/// The CPU render at `w` x `h`, the picture every browser draw is held to.
fn cpu_picture(scene: &sdfc::Scene, w: usize, h: usize) -> Vec<u8> {
    let opts = RenderOptions {
        width: w,
        height: h,
        ..RenderOptions::default()
    };
    let cpu = render(scene, &opts, None).expect("cpu render");
    cpu.image.rgb().to_vec()
}

/// Holds a browser picture to the CPU's: at most 3% of pixels off by more than 24/255 and
/// 10% by more than 6/255 (the GPU's f32 against the CPU's, on edges and in the fog).
fn compare(what: &str, got: &Readback, want: &[u8], failures: &mut Vec<String>) {
    let (w, h) = got.size;
    let coarse = differing(&got.rgb, want, 24);
    let fine = differing(&got.rgb, want, 6);
    eprintln!(
        "{what}: drawn by {} in {:.0} ms: {fine} pixels differ by more than 6/255, {coarse} by more than 24/255, of {}",
        got.api,
        got.ms,
        w * h
    );
    let n = (w * h) as f64;
    if got.rgb.len() != want.len() || coarse as f64 > 0.03 * n || fine as f64 > 0.10 * n {
        failures.push(format!(
            "{what}: {coarse} pixels differ by more than 24/255, {fine} by more than 6/255"
        ));
    }
}

/// A 2D field that is NaN for x < 0 and infinite for x > 0, y > 0.
pub const NON_FINITE_2D: &str = "bounds box(vec2(-2.0), vec2(2.0));
scene(p: vec2) -> f32 { return sqrt(p.x) + 1.0 / max(-p.y, 0.0) - 1.0; }
";

/// Each page, loaded headless, draws what `sdfc render` draws at the same size, with
/// WebGL2 and with WebGPU; left to choose, it draws with WebGPU.
#[test]
fn exported_pages_render_what_sdfc_render_renders() {
    let Some(binary) = chromium() else { return };
    let dir = std::env::temp_dir().join(format!("sdfc-pages-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut browser = Browser::start(&binary, "pages");
    let webgpu = webgpu_works(&mut browser, &dir);
    let (w, h) = (64usize, 48usize);
    let mut failures = Vec::new();
    let mut scenes: Vec<(&str, sdfc::Scene)> = [
        "sphere.sdf",
        "snowman.sdf",
        "material.sdf",
        "circle.sdf",
        "star.sdf",
    ]
    .into_iter()
    .map(|name| (name, load_file(&examples_dir().join(name)).expect("loads")))
    .collect();
    // NaN left of x = 0, infinity above y = 0 on the right: magenta, as on the CPU.
    scenes.push((
        "non-finite 2D field",
        load_text("nonfinite.sdf", NON_FINITE_2D).expect("loads"),
    ));
    for (name, scene) in scenes {
        let page = sdfc::codegen::html(&scene, name, &["a fact".to_string()]).expect("exports");
        assert!(
            !page.contains("http://") && !page.contains("https://"),
            "{name}: the page refers to the network"
        );
        let path = dir.join(format!(
            "{}.html",
            name.trim_end_matches(".sdf").replace(' ', "-")
        ));
        std::fs::write(&path, &page).expect("write page");
        let want = cpu_picture(&scene, w, h);
        if name.starts_with("non-finite") {
            let magenta = want.chunks(3).filter(|p| p == &[255, 0, 255]).count();
            assert!(
                magenta > w * h / 2,
                "{name}: only {magenta} magenta pixels on the CPU"
            );
        }
        let mut pictures = Vec::new();
        let apis: &[&str] = if webgpu {
            &["webgl2", "webgpu"]
        } else {
            &["webgl2"]
        };
        for api in apis {
            match readback(&mut browser, &path, &format!("readback={w}x{h}&api={api}")) {
                Ok(got) => {
                    if got.api != *api {
                        failures.push(format!("{name}: asked for {api}, drawn by {}", got.api));
                    }
                    assert_eq!(got.size, (w, h), "{name} {api}");
                    compare(&format!("{name} {api}"), &got, &want, &mut failures);
                    pictures.push(got.rgb);
                }
                Err(e) => failures.push(format!("{name} {api}: {e}")),
            }
        }
        if let [a, b] = &pictures[..] {
            eprintln!(
                "{name}: WebGL2 and WebGPU differ in {} pixels (by more than 1/255 in {})",
                differing(a, b, 0),
                differing(a, b, 1)
            );
        }
    }
    // Left to choose, the page takes WebGPU where there is one.
    let path = dir.join("sphere.html");
    match readback(&mut browser, &path, &format!("readback={w}x{h}")) {
        Ok(got) => {
            let expected = if webgpu { "webgpu" } else { "webgl2" };
            if got.api != expected {
                failures.push(format!(
                    "sphere.sdf: left to choose, drawn by {} not {expected}",
                    got.api
                ));
            }
        }
        Err(e) => failures.push(format!("sphere.sdf (either API): {e}")),
    }
    // A browser without WebGPU gets WebGL2 (and the same picture).
    browser
        .call(
            "Page.addScriptToEvaluateOnNewDocument",
            json!({ "source": "Object.defineProperty(Navigator.prototype, 'gpu', { get: () => undefined });" }),
        )
        .expect("hide WebGPU");
    match readback(&mut browser, &path, &format!("readback={w}x{h}")) {
        Ok(got) => {
            if got.api != "webgl2" {
                failures.push(format!(
                    "sphere.sdf without WebGPU: drawn by {} not webgl2",
                    got.api
                ));
            }
            let scene = load_file(&examples_dir().join("sphere.sdf")).expect("loads");
            compare(
                "sphere.sdf without WebGPU",
                &got,
                &cpu_picture(&scene, w, h),
                &mut failures,
            );
        }
        Err(e) => failures.push(format!("sphere.sdf without WebGPU: {e}")),
    }
    drop(browser);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The README's hosts, as files under `hosts/` that the README shows verbatim.
fn readme_hosts() -> Vec<(&'static str, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README");
    ["uniforms.js", "webgl2.js", "webgpu.js"]
        .into_iter()
        .map(|name| {
            let code = std::fs::read_to_string(root.join("hosts").join(name)).expect("host");
            assert!(
                readme.contains(&format!("```js\n{code}```")),
                "README.md does not show hosts/{name} as it is (in a ```js block)"
            );
            (name, code)
        })
        .collect()
}

/// A page that runs the README's hosts on the shaders and layouts in `stages`, and resolves
/// `window.sdfcReadback` with the canvas's pixels as a PNG data URL.
fn host_page(hosts: &[(&str, String)], stages: &Value, w: usize, h: usize) -> String {
    let code: String = hosts.iter().map(|(_, c)| c.as_str()).collect();
    let stages = serde_json::to_string(stages)
        .expect("json")
        .replace("</", "<\\/");
    format!(
        r#"<!doctype html>
<html><body><canvas id="c" width="{w}" height="{h}"></canvas>
<script>
{code}</script>
<script>
const STAGES = {stages};
window.sdfcReadback = (async function () {{
  const canvas = document.getElementById('c');
  const start = performance.now();
  if (location.hash === '#webgl2') {{
    drawWebGL2(canvas, STAGES.glsl.vertex, STAGES.glsl.fragment);
    return {{ api: 'webgl2', png: canvas.toDataURL('image/png'), ms: performance.now() - start }};
  }}
  const {{ device, texture }} = await drawWebGPU(canvas, STAGES.wgsl.vertex, STAGES.wgsl.fragment);
  const row = Math.ceil(texture.width * 4 / 256) * 256;
  const buffer = device.createBuffer({{ size: row * texture.height, usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ }});
  const encoder = device.createCommandEncoder();
  encoder.copyTextureToBuffer({{ texture }}, {{ buffer, bytesPerRow: row }}, [texture.width, texture.height]);
  device.queue.submit([encoder.finish()]);
  await buffer.mapAsync(GPUMapMode.READ);
  const src = new Uint8Array(buffer.getMappedRange());
  const image = new ImageData(texture.width, texture.height);
  const bgra = texture.format === 'bgra8unorm';
  for (let y = 0; y < texture.height; y++) for (let x = 0; x < texture.width; x++) {{
    const i = y * row + x * 4, o = (y * texture.width + x) * 4;
    image.data.set([src[i + (bgra ? 2 : 0)], src[i + 1], src[i + (bgra ? 0 : 2)], 255], o);
  }}
  const copy = document.createElement('canvas');
  copy.width = texture.width; copy.height = texture.height;
  copy.getContext('2d').putImageData(image, 0, 0);
  return {{ api: 'webgpu', png: copy.toDataURL('image/png'), ms: performance.now() - start }};
}})();
</script></body></html>
"#
    )
}

/// The README's WebGL2 and WebGPU hosts, fed only what `sdfc compile --layout` writes, draw
/// what `sdfc render` draws (params of every width, an unused param, 2D and 3D).
#[test]
fn the_readme_hosts_draw_from_the_layout_json() {
    let hosts = readme_hosts();
    let Some(binary) = chromium() else { return };
    let dir = std::env::temp_dir().join(format!("sdfc-hosts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // knobs with a param the shader never reads, ahead of one it does.
    let knobs = std::fs::read_to_string(examples_dir().join("knobs.sdf")).expect("knobs");
    let unused = dir.join("unused.sdf");
    std::fs::write(
        &unused,
        knobs.replace(
            "param offset:",
            "param unused: vec2 = vec2(7.0, 9.0);\nparam offset:",
        ),
    )
    .expect("write scene");
    let scenes = [
        examples_dir().join("snowman.sdf"),
        examples_dir().join("star.sdf"),
        data_dir().join("ok/params.sdf"),
        unused,
    ];
    let mut browser = Browser::start(&binary, "hosts");
    let webgpu = webgpu_works(&mut browser, &dir);
    let (w, h) = (64usize, 48usize);
    let mut failures = Vec::new();
    let mut saw_unused = false;
    for scene_path in &scenes {
        let name = display_name(scene_path);
        let scene_s = scene_path.display().to_string();
        let mut stages = json!({});
        for target in ["glsl", "wgsl"] {
            for stage in ["vertex", "fragment"] {
                let code = dir.join(format!("{target}-{stage}.txt"));
                let layout = dir.join(format!("{target}-{stage}.json"));
                let (status, _, stderr) = sdfc(&[
                    "compile",
                    &scene_s,
                    "--target",
                    target,
                    "--stage",
                    stage,
                    "-o",
                    &code.display().to_string(),
                    "--layout",
                    &layout.display().to_string(),
                ]);
                assert_eq!(status, 0, "{name} {target} {stage}: {stderr}");
                let layout: Value =
                    serde_json::from_str(&std::fs::read_to_string(&layout).expect("layout"))
                        .expect("layout JSON");
                let params = layout["params"].as_array().cloned().unwrap_or_default();
                saw_unused |= params.iter().any(|p| p["used"] == json!(false));
                stages[target][stage] = json!({
                    "code": std::fs::read_to_string(&code).expect("code"),
                    "layout": layout,
                });
            }
        }
        let page = dir.join("host.html");
        std::fs::write(&page, host_page(&hosts, &stages, w, h)).expect("write page");
        let scene = load_file(scene_path).expect("loads");
        let want = cpu_picture(&scene, w, h);
        let apis: &[&str] = if webgpu {
            &["webgl2", "webgpu"]
        } else {
            &["webgl2"]
        };
        for api in apis {
            match readback(&mut browser, &page, api) {
                Ok(got) => compare(&format!("{name} {api} host"), &got, &want, &mut failures),
                Err(e) => failures.push(format!("{name} {api} host: {e}")),
            }
        }
    }
    assert!(saw_unused, "no scene had a param the shader does not read");
    drop(browser);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[path = "../../benches/common/mod.rs"]
mod common;

/// First-frame time in SwiftShader (compiling the shaders and drawing one 128x96 frame, in
/// a fresh browser each time, so no shader cache helps) for `crowd.sdf`, generated CSG
/// scenes and every example, with each API; where rolling unions into loops changes a
/// shader, the unrolled one is timed beside it. A measurement, not a check:
/// `cargo test --test it first_frame -- --ignored --nocapture` (`SDFC_FIRST_FRAME_LIMIT`
/// seconds per frame, 60 unless set; `SDFC_FIRST_FRAME_RUNS` runs of each, the best
/// reported, 1 unless set: on a busy machine the best is the least disturbed;
/// `SDFC_FIRST_FRAME_ONLY` a part of the names of the scenes to time, all unless set).
#[test]
#[ignore = "a measurement; takes minutes"]
fn first_frame_in_swiftshader() {
    let Some(binary) = chromium() else { return };
    let limit = std::env::var("SDFC_FIRST_FRAME_LIMIT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let runs: usize = std::env::var("SDFC_FIRST_FRAME_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1);
    let dir = std::env::temp_dir().join(format!("sdfc-first-frame-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let crowd = std::fs::read_to_string(examples_dir().join("crowd.sdf")).expect("crowd");
    let mut scenes = vec![
        ("crowd.sdf".to_string(), crowd),
        ("CSG of 50".to_string(), common::csg_source(50, 7)),
        ("CSG of 200".to_string(), common::csg_source(200, 7)),
    ];
    for f in sdf_files(&examples_dir()) {
        let name = display_name(&f);
        if !name.ends_with("crowd.sdf") {
            scenes.push((name, std::fs::read_to_string(&f).expect("example")));
        }
    }
    if let Ok(only) = std::env::var("SDFC_FIRST_FRAME_ONLY") {
        scenes.retain(|(name, _)| name.contains(&only));
    }
    let unrolled = sdfc::codegen::Extras {
        unrolled: true,
        ..Default::default()
    };
    for (name, text) in &scenes {
        let scene = load_text(name, text).expect("loads");
        let page = sdfc::codegen::html(&scene, name, &[]).expect("exports");
        let plain = sdfc::codegen::html_with(&scene, name, &[], &unrolled).expect("exports");
        let mut variants = vec![("", page)];
        if plain != variants[0].1 {
            variants.push((" (unrolled)", plain));
        }
        for (what, page) in &variants {
            let path = dir.join("page.html");
            std::fs::write(&path, page).expect("write page");
            for api in ["webgl2", "webgpu"] {
                let mut times = Vec::new();
                let mut failed = None;
                for _ in 0..runs {
                    let mut browser = Browser::start(&binary, "first-frame");
                    browser.timeout = Duration::from_secs(limit);
                    let t = std::time::Instant::now();
                    let got = readback(&mut browser, &path, &format!("readback=128x96&api={api}"));
                    let wall = t.elapsed().as_secs_f64();
                    match got {
                        Ok(r) => times.push((r.ms / 1000.0, wall)),
                        Err(e) => failed = Some(format!("none after {wall:.0} s ({e})")),
                    }
                }
                match failed {
                    Some(why) => eprintln!("first frame: {name}{what} {api}: {why}"),
                    None => {
                        let best = times.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
                        let all: Vec<String> =
                            times.iter().map(|t| format!("{:.2}", t.0)).collect();
                        eprintln!(
                            "first frame: {name}{what} {api}: {best:.2} s in the page (best of {}: {}), {:.2} s with the load",
                            times.len(),
                            all.join(" "),
                            times.iter().map(|t| t.1).fold(f64::INFINITY, f64::min)
                        );
                    }
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
